"""The size of one object's merged recording with the shake test's poses every k-th step.

    python benchmarks/bench_pose_every.py [--object bunny] [--every 1 4 10] [--store data/derived]

For each k: ``pipeline.py --where object=OBJECT -P verify.pose_every=k`` on the default
params into a report folder of its own (k = 1 is the default run's, cached; the other values
recompute only that object's verify tasks), then the merged ``OBJECT.rrd``'s size, the MB of
its verify task recordings, the run's wall time, and whether every verdict equals k = 1's.
Writes ``benchmarks/results/bench_pose_every.csv``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import describe, load_average, write_rows

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "bench_pose_every.csv"


def verify_megabytes(recordings: Path, obj: str, store: Path) -> float:
    """MB of the verify task recordings merged into ``recordings/<obj>.rrd`` (its sources listing)."""
    import json

    listing = json.loads((recordings / f".{obj}.rrd.sources").read_text())
    return sum((store / e / "recording.rrd").stat().st_size for e in listing
               if e.startswith("verify/") and (store / e / "recording.rrd").is_file()) / 1e6


def verdicts_of(obj: str, k: int, store: Path) -> dict[str, bool]:
    """verify task name -> passed, for the object's grasps with verify.pose_every = k (from the store)."""
    import json

    sys.path.insert(0, str(ROOT))
    from geocage.workflow.cache import Store
    from geocage.workflow.graph import build_graph
    from geocage.workflow.params import load_params

    params, base = load_params(ROOT / "params.yaml", [f"verify.pose_every={k}"])
    return {t.name: json.loads((Store(store).path("verify", t.key) / "result.json").read_text())["passed"]
            for t in build_graph(params, base) if t.stage == "verify" and t.label["object"] == obj}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--object", default="bunny")
    parser.add_argument("--every", nargs="+", type=int, default=[1, 4, 10])
    parser.add_argument("--store", default=str(ROOT / "data" / "derived"))
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    rows, verdicts = [], {}
    with tempfile.TemporaryDirectory() as scratch:
        for k in args.every:
            reports = Path(scratch) / f"k{k}"
            command = [sys.executable, str(ROOT / "pipeline.py"), "--store", args.store, "--reports", str(reports),
                       "--where", f"object={args.object}", "--jobs", str(args.jobs), "--no-progress",
                       f"-Pverify.pose_every={k}"]
            start = time.perf_counter()
            subprocess.run(command, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            wall = time.perf_counter() - start
            verdicts[k] = verdicts_of(args.object, k, Path(args.store))
            merged = reports / "partial" / "latest" / "recordings" / f"{args.object}.rrd"  # a --where run: partial
            rows.append({"object": args.object, "pose_every": k, "merged_mb": round(merged.stat().st_size / 1e6, 1),
                         "verify_mb": round(verify_megabytes(merged.parent, args.object, Path(args.store)), 1),
                         "run_wall_s": round(wall, 1),
                         "verdicts_equal_k1": verdicts[k] == verdicts[args.every[0]],
                         "load_average": load_average(), "machine": describe()})
            print(rows[-1], flush=True)
    write_rows(RESULTS, rows)
    print(f"wrote {RESULTS.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
