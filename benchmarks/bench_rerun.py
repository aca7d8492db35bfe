"""A rerun of the full experiment with nothing changed: how long it takes to find that
nothing needs computing (every artefact file's hash is checked), publish the reports and
write run.json.

    python benchmarks/bench_rerun.py [--repeat 3]

Uses the project's store (data/derived, after a full run) and a copy of reports/ in a
temporary folder (so the committed reports and run.json stay as they are, while the
merged recordings are found up to date as in the real folder). Appends one row per
repeat to benchmarks/results/bench_rerun.csv and prints the machine.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
from machine import describe

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--store", default=str(ROOT / "data" / "derived"))
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_rerun.csv"))
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        reports = Path(tmp) / "reports"
        shutil.copytree(ROOT / "reports", reports, symlinks=True)
        cmd = [sys.executable, str(ROOT / "pipeline.py"), "--store", args.store, "--reports", str(reports),
               "--no-progress"]
        for repeat in range(args.repeat):
            start = time.perf_counter()
            done = subprocess.run(cmd, capture_output=True, text=True)
            seconds = time.perf_counter() - start
            computed = sum(int(line.split(": ", 1)[1].split()[0]) for line in done.stdout.splitlines()
                           if " computed, " in line)
            merged = sum(line.startswith("merging ") for line in done.stderr.splitlines())
            if done.returncode != 0:
                raise SystemExit(f"the rerun failed (exit {done.returncode}):\n{done.stderr[-2000:]}")
            rows.append({"repeat": repeat + 1, "seconds": round(seconds, 2), "tasks_computed": computed,
                         "recordings_merged": merged, "machine": describe()})
            print(f"rerun {repeat + 1}: {seconds:.1f} s, {computed} task(s) computed, {merged} recording(s) merged")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(out, index=False)
    print(f"machine: {describe()}\nwrote {out}")


if __name__ == "__main__":
    main()
