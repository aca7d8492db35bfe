"""Time every stage per task on the four objects, from an empty cache, with the default params.

    python benchmarks/bench_stages.py [--samples 2] [--until remesh] [--jobs 1]
    python benchmarks/bench_stages.py --samples 10 --until aggregate --jobs 2 \
        --out benchmarks/results/bench_full.csv      # the full default experiment, cold

Runs the real pipeline into a temporary store, then reads each task's wall time from
its meta.json, then runs it once more on the same store (nothing changed: nothing
should be computed) and times that too. Writes one row per task to the CSV and prints
the median per stage and object and the summed task time per stage, with the machine.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
from machine import describe

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=2)
    parser.add_argument("--until", default="remesh")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_stages.csv"))
    parser.add_argument("--workdir", help="keep the store and reports in this (new or empty) folder")
    args = parser.parse_args()
    if args.workdir:
        Path(args.workdir).mkdir(parents=True, exist_ok=True)
        if any(Path(args.workdir).iterdir()):
            parser.error(f"--workdir {args.workdir} is not empty: the run must start cold")
    with (contextlib.nullcontext(args.workdir) if args.workdir else tempfile.TemporaryDirectory()) as tmp:
        store = Path(tmp) / "derived"
        start = time.perf_counter()
        cmd = [sys.executable, str(ROOT / "pipeline.py"), "--store", str(store), "--reports",
               str(Path(tmp) / "reports"), "--until", args.until, "--jobs", str(args.jobs),
               "-P", f"experiment.samples={args.samples}", "--no-progress"]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        total = time.perf_counter() - start
        start = time.perf_counter()
        rerun = subprocess.run(cmd, check=True, capture_output=True, text=True)
        rerun_time = time.perf_counter() - start
        computed = [line for line in rerun.stdout.splitlines() if " computed, " in line]
        rows = []
        for meta_path in store.glob("*/*/meta.json"):
            meta = json.loads(meta_path.read_text())
            rows.append({**{k: meta["label"].get(k) for k in ("object", "sample", "scale", "hand", "cage")},
                         "stage": meta["stage"], "wall_time_s": round(meta["wall_time"], 3),
                         "vertices": meta["summary"].get("vertices"),
                         "edges_within_30pct": meta["summary"].get("edges_within_30pct"),
                         "genus": meta["summary"].get("genus")})
    table = pd.DataFrame(rows).sort_values(["stage", "object", "sample", "scale"], na_position="first")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False)
    print(f"machine: {describe()}")
    print(f"pipeline wall time (until {args.until}, K={args.samples}, --jobs {args.jobs}): {total:.1f} s")
    print("median wall time per task, s:")
    print(table.groupby(["stage", "object"], sort=False)["wall_time_s"].median().unstack().round(2).to_string())
    print("summed task time per stage, s (tasks):")
    per_stage = table.groupby("stage", sort=False)["wall_time_s"].agg(["sum", "count"]).round(1)
    print(per_stage.to_string())
    print(f"rerun with nothing changed: {rerun_time:.1f} s; " + "; ".join(computed))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
