"""What a verdict depends on: the shake test's unstated parameters, each varied alone, on the cached grasps.

    python benchmarks/shake_sensitivity.py [--params params.yaml] [--store data/derived]
        [--reports reports] [--jobs 2] [--only NAME ...] [--no-run]

The paper fixes 10 motions of 100 steps and friction 1; it does not say how far a motion
turns the hand, how fast, or how close "within a small distance of the hand" is. This
script varies each of the three alone around the params' values, every hand and cage of
the params' experiment (:func:`geocage.reporting.sensitivity.variants`):

* the rotation per motion and the angular speed are **simulated**: the pipeline runs up to
  verify with ``-P`` overrides on the same store (synthesize, the mesh stages and certify
  are cached; only verify computes), one variant after the other, each on ``--jobs``
  workers. At pi/2 rad/s a turn of pi/3 lasts 0.667 s, more than 100 steps of 1/240 s:
  that variant gives each motion 160 steps (the turn fills the motion, no hold after it);
* the success distance is **derived** from the params' own run, which records for every
  grasp whether the object touched the floor and its exact final distance
  (:func:`geocage.reporting.sensitivity.verdict_at_distance` says when that is exact).

It writes ``REPORTS/shake_sensitivity/verdicts.csv`` (one row per variant and grasp) and
``sweep.json`` (the variants, the commit, each variant's wall time and the total), then the
report ``REPORTS/shake_sensitivity.md`` and its plot ``REPORTS/shake_sensitivity.png`` (``python -m
geocage.reporting.sensitivity_report`` regenerates both from the CSV and sweep.json alone). ``--no-run`` reads
the store only (every variant must have run); ``--only`` runs just the named variants.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ablation import ablation_parser, run_pipeline, verify_table  # noqa: E402
from ablation_paired import git_commit  # noqa: E402
from machine import describe  # noqa: E402

from geocage.reporting import sensitivity, sensitivity_report  # noqa: E402
from geocage.workflow.cache import Store  # noqa: E402
from geocage.workflow.params import load_params  # noqa: E402

RESULT_FIELDS = ("passed", "fell", "final_distance", "decided_by", "steps")


def verify_rows(params: Path, store: Store, overrides: list[str]) -> pd.DataFrame:
    """Every verify task's label and result fields under the params with ``overrides``, from the
    store (replicate 1 only: the verdict Table I reports)."""
    table = verify_table(params, store, overrides, fields=RESULT_FIELDS)
    if "replicate" in table.columns:
        table = table[table["replicate"].isna() | (table["replicate"] == 1)]
    return table[sensitivity.LABELS + list(RESULT_FIELDS)].reset_index(drop=True)


def main() -> None:
    parser = ablation_parser(__doc__)
    parser.add_argument("--only", nargs="*", default=None, help="run only these variants (names in sweep.json)")
    parser.add_argument("--no-run", action="store_true", help="read the store only")
    args = parser.parse_args()
    params, store = Path(args.params).resolve(), Path(args.store)
    folder = Path(args.reports) / "shake_sensitivity"
    loaded, _ = load_params(params)
    variants = sensitivity.variants(loaded.verify.model_dump())
    walls: dict[str, float] = {}
    started = time.perf_counter()
    tables = []
    with tempfile.TemporaryDirectory() as scratch:
        for variant in variants:
            if variant.derived_from is not None:
                continue
            if not args.no_run and (args.only is None or variant.name in args.only):
                print(f"== {variant.name}: {' '.join(variant.overrides) or 'the params as they are'}", flush=True)
                start = time.perf_counter()
                run_pipeline(params, store, Path(scratch) / variant.name, args.jobs, *variant.overrides,
                             until="verify")
                walls[variant.name] = round(time.perf_counter() - start, 1)
            tables.append(verify_rows(params, Store(store), list(variant.overrides)).assign(variant=variant.name))
    total = round(time.perf_counter() - started, 1)
    simulated = pd.concat(tables, ignore_index=True)
    verdicts = sensitivity.with_derived(simulated, variants, loaded.verify.distance_threshold)
    folder.mkdir(parents=True, exist_ok=True)
    verdicts.to_csv(folder / "verdicts.csv", index=False)
    try:
        shown = str(params.relative_to(ROOT))
    except ValueError:
        shown = params.name
    computed = {**git_commit(), "machine": describe(), "jobs": args.jobs}
    previous = folder / "sweep.json"
    if not walls and previous.exists():  # --no-run: keep what describes the run that computed the variants
        old = json.loads(previous.read_text())
        walls, total = old.get("wall_s", {}), old.get("total_wall_s")
        computed = {k: old[k] for k in ("commit", "dirty", "machine", "jobs") if k in old}
    info = {"params": shown, **computed,
            "base": sensitivity.base_values(loaded.verify.model_dump()),
            "variants": [v.as_dict() for v in variants], "wall_s": walls,
            "total_wall_s": total if walls else None}
    (folder / "sweep.json").write_text(json.dumps(info, indent=1) + "\n")
    print(f"wrote {folder / 'verdicts.csv'} ({len(verdicts)} rows); total {total} s", flush=True)
    print(f"wrote {sensitivity_report.write_report(folder)}")


if __name__ == "__main__":
    main()
