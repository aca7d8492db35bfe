"""Ablation: what fewer hull vertices would buy in verify time, and what they would change.

    python benchmarks/ablation_hulls.py [--caps 64 32] [--params params.yaml] [--jobs 2] [--store data/derived]

The closed nets of scale 1 (about 1000 spheres round the whole object) spend their time in
Bullet's sphere-hull distance tests, whose cost grows with the hulls' vertex count
(``decompose.max_ch_vertex``, 128 by default): no verify task of theirs can get under 2 s
with the same bodies. This script reruns ``decompose``, ``synthesize`` and ``verify`` with
each cap in ``--caps`` (the hands are placed on and closed round the hulls too, so the
grasps themselves can change), on the cached meshes and scores, publishing to a scratch
folder, and writes ``reports/hull_ablation.md``: per cap, the summed and the largest task
times of synthesize and verify, the verify tasks above 2 s, the passes per hand and cage,
and how many verify tasks give a different ``passed`` than the default run, per hand.
Run the default experiment first (``python pipeline.py``). The figures are task times
(each task's ``meta.json``), so they do not depend on what else the machine runs between
tasks, but they do depend on the machine.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import pandas as pd
from ablation import ablation_parser, run_pipeline, verify_table
from machine import describe

from geocage.workflow.cache import Store
from geocage.workflow.graph import build_graph
from geocage.workflow.params import load_params

STAGES = ("decompose", "synthesize", "verify")


def task_times(params: Path, store: Store, overrides: list[str]) -> pd.DataFrame:
    """Label, stage and wall time of every decompose, synthesize and verify task under ``overrides``."""
    loaded, base = load_params(params, overrides)
    rows = []
    for task in build_graph(loaded, base):
        if task.stage not in STAGES:
            continue
        meta = json.loads((store.path(task.stage, task.key) / "meta.json").read_text())
        rows.append({"stage": task.stage, **task.label, "seconds": float(meta["wall_time"])})
    return pd.DataFrame(rows)


def summary(times: pd.DataFrame, table: pd.DataFrame, default: pd.DataFrame, label: str) -> dict:
    """One row of the report: times, tasks above 2 s, passes and flips against ``default``."""
    verify = times[times.stage == "verify"]
    keys = ["object", "scale", "sample", "hand", "cage"]
    joined = table.merge(default, on=keys, suffixes=("", "_default"))
    flips = joined[joined.passed != joined.passed_default]
    row = {"hull vertices": label,
           "decompose s": round(times[times.stage == "decompose"].seconds.sum(), 1),
           "synthesize s": round(times[times.stage == "synthesize"].seconds.sum(), 1),
           "verify s": round(verify.seconds.sum(), 1),
           "net verify s": round(verify[verify.hand == "net"].seconds.sum(), 1),
           "max verify task s": round(verify.seconds.max(), 2),
           "verify tasks > 2 s": int((verify.seconds > 2.0).sum()),
           "passed": int(table.passed.sum()),
           "passed differently": f"{len(flips)} (+{int(flips.passed.sum())} / -{int((~flips.passed).sum())})"}
    for hand, part in joined.groupby("hand"):
        changed = part[part.passed != part.passed_default]
        row[f"{hand}: passes, flips"] = f"{int(part.passed.sum())}, {len(changed)}"
    return row


def markdown(frame: pd.DataFrame) -> list[str]:
    """The frame as a Markdown table, its index as the first column."""
    head = [str(frame.index.name or "")] + [str(c) for c in frame.columns]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join([str(i)] + [str(v) for v in row]) + " |" for i, row in zip(frame.index, frame.values)]
    return lines


def main(argv=None) -> int:
    parser = ablation_parser(__doc__)
    parser.add_argument("--caps", type=int, nargs="+", default=[64, 32], help="decompose.max_ch_vertex values to try")
    args = parser.parse_args(argv)
    params, store = Path(args.params), Store(Path(args.store))
    loaded, _ = load_params(params, [])
    default_cap = loaded.decompose.max_ch_vertex
    default = verify_table(params, store, [])
    rows = [summary(task_times(params, store, []), default, default, f"{default_cap} (default)")]
    with tempfile.TemporaryDirectory() as scratch:
        for cap in args.caps:
            overrides = [f"decompose.max_ch_vertex={cap}"]
            run_pipeline(params, args.store, Path(scratch) / str(cap), args.jobs, *overrides, until="verify")
            rows.append(summary(task_times(params, store, overrides), verify_table(params, store, overrides),
                                default, str(cap)))
    frame = pd.DataFrame(rows)
    out = Path(args.reports) / "hull_ablation.md"
    lines = [
        "# Hull vertices against verify time (benchmarks/ablation_hulls.py)", "",
        f"Machine: {describe()}. Summed task times in seconds over the {len(default)} verify tasks of Table I "
        "(and their decompose and synthesize tasks); *passed differently*: verify tasks whose `passed` "
        "differs from the default run's (+ now passes, - now fails).", "",
        *markdown(frame.set_index("hull vertices").T), "",
    ]
    out.write_text("\n".join(lines))
    print(out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
