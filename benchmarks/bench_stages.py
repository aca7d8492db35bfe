"""Time every stage per task on the four objects, from an empty cache, with the default params.

    python benchmarks/bench_stages.py [--samples 2] [--until remesh] [--jobs 1]

Runs the real pipeline into a temporary store, then reads each task's wall time from
its meta.json. Writes benchmarks/results/bench_stages.csv (one row per task) and
prints the median per stage and object, with the machine it ran on.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def machine() -> str:
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os

    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=2)
    parser.add_argument("--until", default="remesh")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_stages.csv"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "derived"
        start = time.perf_counter()
        subprocess.run([sys.executable, str(ROOT / "pipeline.py"), "--store", str(store), "--reports",
                        str(Path(tmp) / "reports"), "--until", args.until, "--jobs", str(args.jobs),
                        "-P", f"experiment.samples={args.samples}", "--no-progress"], check=True)
        total = time.perf_counter() - start
        rows = []
        for meta_path in store.glob("*/*/meta.json"):
            meta = json.loads(meta_path.read_text())
            rows.append({**{k: meta["label"].get(k) for k in ("object", "sample", "scale")},
                         "stage": meta["stage"], "wall_time_s": round(meta["wall_time"], 3),
                         "vertices": meta["summary"].get("vertices"),
                         "edges_within_30pct": meta["summary"].get("edges_within_30pct"),
                         "genus": meta["summary"].get("genus")})
    table = pd.DataFrame(rows).sort_values(["stage", "object", "sample", "scale"], na_position="first")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False)
    print(f"machine: {machine()}")
    print(f"pipeline wall time (until {args.until}, K={args.samples}, --jobs {args.jobs}): {total:.1f} s")
    print(table.groupby(["stage", "object"], sort=False)["wall_time_s"].median().unstack().round(2).to_string())
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
