"""Wall time of one fixed configuration at --jobs 1 and --jobs 2, as a ratio, in one run.

    python benchmarks/bench_parallel.py [--samples 4] [--until remesh]

The configuration: the default params.yaml with the cup and the bunny and K samples,
from an empty store each time. Writes benchmarks/results/bench_parallel.csv.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
from machine import describe  # noqa: E402


def timed_run(jobs: int, samples: int, until: str, objects: str) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        subprocess.run([sys.executable, str(ROOT / "pipeline.py"), "--store", str(Path(tmp) / "derived"),
                        "--reports", str(Path(tmp) / "reports"), "--until", until, "--jobs", str(jobs),
                        "--no-progress", "-P", f"experiment.samples={samples}",
                        "-P", f"experiment.objects={objects}"],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=4)
    parser.add_argument("--until", default="remesh")
    parser.add_argument("--objects", default="[cup,bunny]")
    args = parser.parse_args()
    serial = timed_run(1, args.samples, args.until, args.objects)
    parallel = timed_run(2, args.samples, args.until, args.objects)
    out = ROOT / "benchmarks" / "results" / "bench_parallel.csv"
    with open(out, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["objects", "samples", "until", "jobs1_s", "jobs2_s", "speedup", "machine"])
        writer.writerow([args.objects, args.samples, args.until, f"{serial:.2f}", f"{parallel:.2f}",
                         f"{serial / parallel:.2f}", describe()])
    print(f"machine: {describe()}")
    print(f"--jobs 1: {serial:.1f} s, --jobs 2: {parallel:.1f} s, speed-up {serial / parallel:.2f}x")


if __name__ == "__main__":
    main()
