"""Page faults and time of repeated score_mesh calls in a process that only scores, with glibc's
defaults and with the freed memory kept as the pipeline's workers keep it (geocage.workflow.memory).

    python benchmarks/bench_page_faults.py [--rounds 2] [--scale 1]

Each round starts one fresh process per mode; a process reads the store's Table I remeshes
(samples 1-5), calls score_mesh once on each (warm-up), then five times on each, and reports
the minor page faults per call and the median call. Writes
benchmarks/results/bench_page_faults.csv. The remeshes must be in the store
(``python pipeline.py --until remesh``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from machine import describe, load_average, write_rows

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "bench_page_faults.csv"
CHILD = """
import resource, sys, time
from pathlib import Path
import numpy as np
sys.path.insert(0, {benchmarks!r})
from geocage.workflow.memory import keep_freed_memory
kept = keep_freed_memory() if sys.argv[1] == "kept" else False
from bench_scores import store_remeshes
from geocage.scores.scoring import score_mesh
meshes = store_remeshes(Path({params!r}), Path({store!r}), 5)
radius = np.pi / float(sys.argv[2])
for _, _, _, v, f in meshes:
    score_mesh(v, f, radius)
times, start = [], resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _, _, _, v, f in meshes:
    for _ in range(5):
        t = time.perf_counter()
        score_mesh(v, f, radius)
        times.append(time.perf_counter() - t)
faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - start) / len(times)
print(kept, len(meshes), faults, 1e3 * float(np.median(times)))
"""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2, help="fresh processes per mode")
    parser.add_argument("--scale", type=float, default=1.0, help="the ball radius is pi / scale")
    parser.add_argument("--store", default=str(ROOT / "data" / "derived"), help="artefact store with the remeshes")
    args = parser.parse_args(argv)
    code = CHILD.format(benchmarks=str(ROOT / "benchmarks"), params=str(ROOT / "params.yaml"), store=args.store)
    print(f"machine: {describe()}; load average at start: {load_average()}")
    rows = []
    for round_ in range(1, args.rounds + 1):
        for mode in ("glibc defaults", "kept"):
            done = subprocess.run([sys.executable, "-c", code, "kept" if mode == "kept" else "defaults",
                                   str(args.scale)], cwd=ROOT, capture_output=True, text=True)
            if done.returncode:
                raise SystemExit(done.stderr.strip().splitlines()[-1])
            kept, meshes, faults, median = done.stdout.split()[-4:]
            row = {"round": round_, "allocator": mode, "kept_applied": kept == "True", "scale": args.scale,
                   "meshes": int(meshes), "faults_per_call": round(float(faults), 1),
                   "median_ms": round(float(median), 2), "machine": describe()}
            rows.append(row)
            print(f"  round {round_}  {mode:<15} {row['faults_per_call']:8.1f} faults per call, "
                  f"median {row['median_ms']:6.2f} ms")
    write_rows(RESULTS, rows)
    print(f"load average at end: {load_average()}; wrote {RESULTS.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
