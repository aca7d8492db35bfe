"""Cold run time of a whole experiment: the pipeline from an empty artefact store.

    python benchmarks/bench_experiment.py [--params params/extra.yaml] [--reports reports/extra] [--jobs 2]

Runs ``pipeline.py --params P`` into a fresh temporary store, so nothing comes from the
cache, with the reports written to ``--reports`` (kept). The store is deleted after a
run that succeeds and kept (its path printed) after one that fails, so that a rerun
with ``pipeline.py --store`` there computes only what failed. Writes
the wall time, the summed task time per stage (from the run's timings.csv) and the
machine to benchmarks/results/bench_<experiment name>.csv.
"""

from __future__ import annotations

import argparse
import csv
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))
from machine import describe, load_average, write_rows  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params/extra.yaml", help="parameter file of the experiment")
    parser.add_argument("--reports", default="reports/extra", help="where its reports go (kept)")
    parser.add_argument("--jobs", default="2", help="workers, as pipeline.py takes them")
    args = parser.parse_args(argv)

    from geocage.workflow.params import load_params

    params, _ = load_params(ROOT / args.params)
    name = params.experiment.name
    reports = ROOT / args.reports
    print(f"machine: {describe()}; load average at start: {load_average()}")
    tmp = Path(tempfile.mkdtemp(prefix="geocage_cold_"))
    start = time.perf_counter()
    done = subprocess.run([sys.executable, str(ROOT / "pipeline.py"), "--params", str(ROOT / args.params),
                           "--store", str(tmp / "derived"), "--reports", str(reports),
                           "--jobs", args.jobs, "--no-progress"], cwd=ROOT)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        print(f"the run failed (exit {done.returncode}); nothing written; its store is kept in {tmp / 'derived'}")
        return done.returncode
    shutil.rmtree(tmp, ignore_errors=True)
    summed: dict[str, float] = {}
    tasks: dict[str, int] = {}
    with open(reports / "timings.csv", newline="") as handle:
        for row in csv.DictReader(handle):  # the tasks the run computed (all of them: the store was empty)
            summed[row["stage"]] = summed.get(row["stage"], 0.0) + float(row["wall_time_s"])
            tasks[row["stage"]] = tasks.get(row["stage"], 0) + 1
    out = ROOT / "benchmarks" / "results" / f"bench_{name}.csv"
    rows = [{"experiment": name, "params": args.params, "jobs": args.jobs, "stage": stage, "tasks": tasks[stage],
             "summed_task_s": round(seconds, 1), "wall_s": round(wall, 1), "machine": describe(),
             "load_average_end": load_average()} for stage, seconds in summed.items()]
    write_rows(out, rows, lineterminator="\r\n")
    print(f"cold run of {name}: {wall / 60:.1f} min wall, {sum(summed.values()):.0f} s of task time; wrote "
          f"{out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
