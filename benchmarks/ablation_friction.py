"""Ablation: how much of each success is a cage? The same grasps, verified at friction 1, 0.3 and 0.

    python benchmarks/ablation_friction.py [--params params.yaml] [--jobs 2] [--store data/derived]

The Table I run verifies at friction 1, as the paper does (``verify.friction``). This script
reruns only the ``verify`` stage of the same experiment at friction 0.3 and 0, on the same
cached grasps (the grasps do not depend on the verifier's friction), and writes
``reports/friction_ablation.md`` and ``.png``: per hand and cage type, the passes at each
friction and the share of the friction-1 passes that still pass without friction (a grasp
that holds with friction 0 holds by geometry: a cage; one that needs friction is a
friction grasp). Run the default experiment first (``python pipeline.py``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import pandas as pd
from ablation import ablation_parser, run_pipeline, verify_table

from geocage.reporting.tables import HAND_TITLES, wilson_interval
from geocage.workflow.cache import Store

FRICTIONS = (1.0, 0.3, 0.0)


def verify_results(params: Path, store: Store, friction: float) -> pd.DataFrame:
    return verify_table(params, store, [f"verify.friction={friction}"]).assign(friction=friction)


def main() -> None:
    args = ablation_parser(__doc__).parse_args()
    with tempfile.TemporaryDirectory(prefix="geocage_friction_") as scratch:
        for friction in FRICTIONS[1:]:
            run_pipeline(args.params, args.store, Path(scratch) / f"f{friction}", args.jobs,
                         f"verify.friction={friction}", until="verify")
    store = Store(args.store)
    table = pd.concat([verify_results(Path(args.params), store, f) for f in FRICTIONS], ignore_index=True)
    out = Path(args.reports) / "friction_ablation"
    write_report(table, out)
    print(f"wrote {out}.md and .png")


def write_report(table: pd.DataFrame, out: Path) -> None:
    keys = ["object", "scale", "sample", "hand", "cage"]
    wide = table.pivot_table(index=keys, columns="friction", values="passed", aggfunc="first").reset_index()
    lines = ["# Friction ablation: cages and friction grasps", "",
             "Made by `python benchmarks/ablation_friction.py`: every grasp of the default Table I run verified "
             "again, unchanged, at friction 0.3 and 0 (the Table I run uses 1, as the paper). A grasp that passes "
             "at friction 0 holds by geometry alone: it is a cage. Shares with 95 % Wilson intervals.", "",
             "| cage | hand | passes at μ = 1 | at μ = 0.3 | at μ = 0 | μ = 1 passes that pass at μ = 0 (cages) |",
             "|---|---|---|---|---|---|"]
    summary = []
    for (cage, hand), part in wide.groupby(["cage", "hand"], sort=False):
        n = len(part)
        one, mid, zero = (int(part[f].sum()) for f in FRICTIONS)
        kept = int((part[1.0] & part[0.0]).sum())
        low, high = wilson_interval(kept, one) if one else (float("nan"), float("nan"))
        share = f"{100 * kept / one:.0f} % ({kept}/{one}; {100 * low:.0f}–{100 * high:.0f})" if one else "–"
        lines.append(f"| {cage} | {HAND_TITLES.get(hand, hand)} | {one}/{n} ({100 * one / n:.0f} %) | "
                     f"{mid}/{n} ({100 * mid / n:.0f} %) | {zero}/{n} ({100 * zero / n:.0f} %) | {share} |")
        summary.append({"cage": cage, "hand": hand, "n": n, "pass_1": one, "pass_03": mid, "pass_0": zero,
                        "cages": kept})
    frame = pd.DataFrame(summary)
    total_one, total_kept = int(frame["pass_1"].sum()), int(frame["cages"].sum())
    lines += ["", f"Over all hands and cages: {total_kept} of {total_one} friction-1 passes "
              f"({100 * total_kept / max(total_one, 1):.0f} %) also pass without friction.", "",
              "Per object and scale (passes at μ = 1 / μ = 0, all hands and both cages):", "",
              "| object | scale | μ = 1 | μ = 0 |", "|---|---|---|---|"]
    for (obj, scale), part in wide.groupby(["object", "scale"], sort=False):
        lines.append(f"| {obj} | {scale:g} | {int(part[1.0].sum())}/{len(part)} | {int(part[0.0].sum())}/{len(part)} |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    plot(frame, out.with_suffix(".png"))


def plot(frame: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(8, 3.6))
    labels = [f"{row.cage} {HAND_TITLES.get(row.hand, row.hand)}" for row in frame.itertuples()]
    x = np.arange(len(frame))
    for offset, column, name in ((-0.25, "pass_1", "μ = 1"), (0.0, "pass_03", "μ = 0.3"), (0.25, "pass_0", "μ = 0")):
        k, n = frame[column].to_numpy(), frame["n"].to_numpy()
        rate = k / n
        low, high = np.array([wilson_interval(int(a), int(b)) for a, b in zip(k, n)]).T
        ax.errorbar(x + offset, 100 * rate, yerr=[100 * np.maximum(rate - low, 0), 100 * np.maximum(high - rate, 0)], fmt="o", ms=4,
                    capsize=2, lw=0.8, label=name)
    ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("success, % (95 % Wilson)")
    ax.set_ylim(-5, 105)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


if __name__ == "__main__":
    main()
