"""Sizes of the merged recordings of a run, and what takes the space in them.

    python benchmarks/bench_recordings.py --label before   # after a full default run
    python benchmarks/bench_recordings.py --label after

Reads ``reports/recordings/*.rrd`` (or --folder) and appends one row per file to
``benchmarks/results/bench_recordings.csv``: the label, the file, its size in MB and,
per stage, the MB of the task recordings that went into it (from the merge's
``.<object>.rrd.sources`` listing and the store).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd
from machine import describe

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def stage_megabytes(folder: Path, obj: str, store: Path) -> dict[str, float]:
    """MB of task recordings per stage that went into ``<obj>.rrd`` (its ``.sources`` listing)."""
    listing = folder / f".{obj}.rrd.sources"
    if not listing.is_file():
        return {}
    totals: dict[str, float] = {}
    for entry in json.loads(listing.read_text()):
        rrd = store / entry / "recording.rrd"
        if "/" in entry and rrd.is_file():
            stage = entry.split("/", 1)[0]
            totals[stage] = totals.get(stage, 0.0) + rrd.stat().st_size / 1e6
    return {stage: round(mb, 2) for stage, mb in sorted(totals.items())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--label", required=True)
    parser.add_argument("--folder", default=str(ROOT / "reports" / "recordings"))
    parser.add_argument("--store", default=str(ROOT / "data" / "derived"))
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_recordings.csv"))
    args = parser.parse_args()
    rows = []
    for path in sorted(Path(args.folder).glob("*.rrd")):
        stages = stage_megabytes(Path(args.folder), path.stem, Path(args.store))
        rows.append({"label": args.label, "file": path.name, "mb": round(path.stat().st_size / 1e6, 2),
                     **{f"{stage}_mb": mb for stage, mb in stages.items()}})
        print(f"{args.label}: {path.name} {rows[-1]['mb']} MB; task recordings per stage, MB: {stages}")
    out = Path(args.out)
    table = pd.DataFrame(rows)
    if out.is_file():
        table = pd.concat([pd.read_csv(out).query("label != @args.label"), table], ignore_index=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(out, index=False)
    print(f"machine: {describe()}\nwrote {out}")


if __name__ == "__main__":
    main()
