"""Noise as sensors make it: every variant of a params file's ``variants:`` section, then the report.

    python benchmarks/noise_sweep.py [--params params/noise_sweep.yaml] [--store data/derived]
        [--reports reports/noise] [--jobs 2] [--only NAME ...] [--no-run]
        [--timings benchmarks/results/bench_noise_sweep.csv]

Each variant is ``pipeline.py`` on the params file with the variant's ``-P`` overrides, on one
store (what two variants share is computed once; ``sigma_1`` is the default run's noise and
comes from its cache), publishing to ``REPORTS/<variant>/``. A variant whose reconstructions
fail for some samples (a scan that Poisson cannot close) still runs the rest; the reasons are
kept from the run's log. Then ``REPORTS/meshes.csv``, ``scores.csv`` and ``grasps.csv``
(geocage/workflow/noise_sweep.py: the mesh stages' artefacts from the store, the rest from each
variant's published results.csv) and ``sweep.json``
(variants, commit, machine, wall time per variant), and the report ``REPORTS/noise.md`` with its
plots (``python -m geocage.reporting.noise_report REPORTS`` regenerates them from those files).
``--no-run`` reads the store only; ``--only`` runs and collects just the named variants (the
tables keep the other variants' rows from earlier runs).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import pandas as pd  # noqa: E402
from ablation_paired import git_commit  # noqa: E402
from machine import describe, load_average, write_rows  # noqa: E402

from geocage.reporting import noise_report  # noqa: E402
from geocage.workflow import noise_sweep as noise  # noqa: E402
from geocage.workflow.cache import Store  # noqa: E402
from geocage.workflow.params import load_params  # noqa: E402

FAILED = re.compile(r"^\s*FAILED (\S+\[.*?\]): (.*)$")


def run_variant(params: Path, store: Path, reports: Path, jobs: int, overrides: list[str]) -> tuple[float, dict]:
    """Run one variant; returns (wall seconds, task name -> failure message)."""
    command = [sys.executable, str(ROOT / "pipeline.py"), "--params", str(params), "--store", str(store),
               "--reports", str(reports), "--jobs", str(jobs), "--no-progress", "--no-recordings",
               *(f"-P{o}" for o in overrides)]
    print("$", " ".join(command[1:]), flush=True)
    start = time.perf_counter()
    process = subprocess.run(command, cwd=ROOT, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - start
    sys.stderr.write(process.stderr)
    reasons = {m.group(1): m.group(2) for m in map(FAILED.match, process.stderr.splitlines()) if m}
    if process.returncode != 0 and not reasons:
        raise SystemExit(f"pipeline.py failed ({process.returncode}) with {' '.join(overrides)}; see above")
    return wall, reasons


def wall_rows(sweep: dict, reports: Path, names: list[str], load_before: str, load_after: str) -> list[dict]:
    """One row per variant just run (its wall time, how many tasks it computed and took from the
    cache, from its run.json, or its partial run's), then the whole run's: the figures
    ``benchmarks/results/bench_noise_sweep.csv`` keeps."""
    run = {"machine": sweep["machine"], "jobs": sweep["jobs"], "commit": sweep["commit"]["commit"][:7]}
    counts = ("computed", "cached", "failed", "computed_verify", "computed_certify")
    rows = []
    for name in names:
        record = reports / name / "run.json"
        if not record.is_file():  # a run with failed tasks publishes under partial/
            record = reports / name / "partial" / "latest" / "run.json"
        tasks = json.loads(record.read_text())["tasks"] if record.is_file() else {}
        variant = sweep["variants"][name]
        rows.append({"variant": name, "overrides": " ".join(variant["overrides"]), "wall_s": variant["wall_s"],
                     "computed": sum(t["computed"] for t in tasks.values()),
                     "cached": sum(t["cached"] for t in tasks.values()),
                     "failed": len(variant["failed"]),
                     "computed_verify": tasks.get("verify", {}).get("computed", 0),
                     "computed_certify": tasks.get("certify", {}).get("computed", 0),
                     **run, "load_before": "", "load_after": ""})
    rows.append({"variant": "all", "overrides": "", "wall_s": sweep["last_run_wall_s"],
                 **{key: sum(row[key] for row in rows) for key in counts},
                 **run, "load_before": load_before, "load_after": load_after})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--params", default=str(ROOT / "params" / "noise_sweep.yaml"))
    parser.add_argument("--store", default=str(ROOT / "data" / "derived"))
    parser.add_argument("--reports", default=str(ROOT / "reports" / "noise"))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--timings", default=str(ROOT / "benchmarks" / "results" / "bench_noise_sweep.csv"),
                        help="where the wall times of the variants run go (default: %(default)s)")
    parser.add_argument("--only", nargs="+", metavar="NAME")
    parser.add_argument("--no-run", action="store_true")
    args = parser.parse_args()
    params_path, reports = Path(args.params).resolve(), Path(args.reports).resolve()
    params, _ = load_params(params_path)
    names = args.only or list(params.variants)
    unknown = sorted(set(names) - set(params.variants))
    if unknown:
        parser.error(f"--only: {params_path} has no variant {', '.join(unknown)} (variants: {', '.join(params.variants)})")
    sweep_file = reports / "sweep.json"
    sweep = json.loads(sweep_file.read_text()) if sweep_file.is_file() else {"variants": {}}
    if not args.no_run:
        total, load_before = time.perf_counter(), load_average()
        for name in names:
            wall, reasons = run_variant(params_path, Path(args.store), reports / name, args.jobs,
                                        list(params.variants[name]))
            sweep["variants"][name] = {"overrides": list(params.variants[name]), "wall_s": round(wall, 1),
                                       "failed": reasons}
        sweep.update(commit=git_commit(), machine=describe(), jobs=args.jobs,
                     last_run_wall_s=round(time.perf_counter() - total, 1), last_run=names)
        write_rows(Path(args.timings), wall_rows(sweep, reports, names, load_before, load_average()))
    for name in names:  # a variant run on its own (pipeline.py with its -P): its wall time from its run.json
        record = reports / name / "run.json"
        if "wall_s" not in sweep["variants"].get(name, {}) and record.is_file():
            run = json.loads(record.read_text())
            wall = (datetime.fromisoformat(run["finished"]) - datetime.fromisoformat(run["started"])).total_seconds()
            sweep["variants"][name] = {"overrides": list(params.variants[name]), "wall_s": round(wall, 1),
                                       "failed": {}, "wall_from": "run.json"}
    reasons = {name: sweep["variants"].get(name, {}).get("failed", {}) for name in names}
    tables = noise.collect(params_path, Store(Path(args.store)), reports, names, reasons)
    reports.mkdir(parents=True, exist_ok=True)
    order = {name: i for i, name in enumerate(params.variants)}
    for table, frame in tables.items():
        path = reports / f"{table}.csv"
        if path.is_file():  # the other variants' rows stay (run and reported one at a time)
            earlier = pd.read_csv(path, keep_default_na=False, na_values=[""])
            frame = pd.concat([earlier[~earlier["variant"].isin(names)], frame], ignore_index=True)
            frame = frame.sort_values("variant", key=lambda v: v.map(order), kind="stable")
        frame.to_csv(path, index=False, lineterminator="\n")
    sweep["params"] = str(params_path.relative_to(ROOT)) if params_path.is_relative_to(ROOT) else params_path.name
    sweep_file.write_text(json.dumps(sweep, indent=1, sort_keys=True) + "\n")
    objects = list(params.experiment.objects)
    shown = list(params.variants)  # one reconstruction of every variant's kind, whichever were run now
    noise_report.plot_meshes([noise.example_meshes(params_path, Store(Path(args.store)), shown, obj) for obj in objects],
                             reports / "noise_meshes.png", [params.objects[obj].up for obj in objects])
    print("report:", noise_report.write(reports))


if __name__ == "__main__":
    main()
