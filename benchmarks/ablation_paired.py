"""A paired ablation: the same grasps' verdicts under the params and under overrides, for the reports' McNemar tests.

    python benchmarks/ablation_paired.py NAME -P KEY=VALUE [-P ...] [--where LABEL=VALUE,...]
        [--params params.yaml] [--reports reports] [--store data/derived] [--jobs 2]

Runs the pipeline up to verify twice on one store (the params as they are, then with the
``-P`` overrides; only the tasks ``--where`` selects), reads every selected grasp's verdict
under both from the store and writes

* ``REPORTS/ablations/NAME.csv``: one row per grasp (object, scale, sample, hand, cage,
  ``baseline``, ``variant``: passed or not), sorted;
* ``REPORTS/ablations/NAME.json``: what was run (the overrides, the selection, the params
  file, the commit) and the wall time of both runs;

then, if REPORTS is a complete run's report folder, regenerates its ``README.md`` (``python -m
geocage.reporting.report``), which tests each ablation with McNemar's exact test per hand and cage. With K = 10 grasps per
cell, a paired test over a hand's grasps is what can see a difference of a few grasps.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ablation import ablation_parser, run_pipeline, verify_table  # noqa: E402

from geocage.reporting.report import write_report  # noqa: E402
from geocage.workflow.cache import Store  # noqa: E402

LABELS = ["object", "scale", "sample", "hand", "cage"]


def paired_verdicts(params: Path, store: Store, overrides: list[str], where: str | None):
    """The grasps' verdicts without and with ``overrides``, one row per grasp."""
    baseline = verify_table(params, store, [], where=where)
    variant = verify_table(params, store, overrides, where=where)
    merged = baseline[LABELS + ["passed"]].merge(variant[LABELS + ["passed"]], on=LABELS,
                                                 suffixes=("_baseline", "_variant"), validate="one_to_one")
    if len(merged) != len(baseline):
        raise SystemExit(f"the overrides {overrides} change which grasps there are: cannot pair them")
    merged = merged.rename(columns={"passed_baseline": "baseline", "passed_variant": "variant"})
    return merged.sort_values(["object", "scale", "sample", "cage", "hand"], kind="stable").reset_index(drop=True)


def git_commit() -> dict:
    def git(*args):
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    return {"commit": git("rev-parse", "HEAD"), "dirty": bool(git("status", "--porcelain", "--", "geocage", "stages"))}


def main() -> None:
    parser = ablation_parser(__doc__)
    parser.add_argument("name", help="the ablation's file name in REPORTS/ablations/")
    parser.add_argument("-P", dest="overrides", action="append", required=True, metavar="KEY=VALUE")
    parser.add_argument("--where", default=None)
    args = parser.parse_args()
    params, reports, store = Path(args.params).resolve(), Path(args.reports), Path(args.store)
    walls = {}
    with __import__("tempfile").TemporaryDirectory() as scratch:
        for side, overrides in (("baseline", []), ("variant", args.overrides)):
            start = time.perf_counter()
            run_pipeline(params, store, Path(scratch) / side, args.jobs, *overrides, until="verify", where=args.where)
            walls[side] = round(time.perf_counter() - start, 1)
    verdicts = paired_verdicts(params, Store(store), args.overrides, args.where)
    folder = reports / "ablations"
    folder.mkdir(parents=True, exist_ok=True)
    verdicts.to_csv(folder / f"{args.name}.csv", index=False)
    try:
        shown = str(params.relative_to(ROOT))
    except ValueError:
        shown = params.name
    info = {"name": args.name, "overrides": args.overrides, "where": args.where, "params": shown,
            **git_commit(), "grasps": len(verdicts), "wall_s": walls}
    (folder / f"{args.name}.json").write_text(json.dumps(info, indent=1) + "\n")
    print(f"wrote {folder / args.name}.csv ({len(verdicts)} grasps; baseline {int(verdicts.baseline.sum())}, "
          f"variant {int(verdicts.variant.sum())} passed)")
    if (reports / "run.json").is_file():  # a report folder of a complete run: its README tests the ablation
        print(f"wrote {write_report(reports)}")


if __name__ == "__main__":
    main()
