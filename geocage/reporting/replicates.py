"""Replicate shakes (``verify.replicates`` > 1): how much of a verdict is the shake's luck.

Every grasp is shaken R times with independent random rotations; replicate 1 is Table I's
verdict. Per grasp the pass fraction p_k = (passes) / R. Per cell (object, scale, hand,
cage) the single shake's outcome y (0 or 1) is read as a one-way random-effects model, a
grasp's own pass probability varying between the cell's K grasps (noisy samples), and its
two variance components are estimated without the bias of plugging in the p_k (one-way
ANOVA, balanced: every grasp R shakes):

    within  = R / (R - 1) * mean_k p_k (1 - p_k)          (between shakes of one grasp)
    between = max(0, var_k(p_k) - within / R)              (between the grasps)

with var_k the population variance over the K grasps; the *within share* is
within / (within + between). Per hand and cage the components are summed over its cells. A single shake
*disagrees with the majority* when its verdict differs from that of more than half of the
grasp's R shakes (R odd; with R even a tie has no majority and is left out).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

GRASP = ["object", "scale", "sample", "hand", "cage"]
CELL = ["hand", "cage", "object", "scale"]
SHAKE_COLUMNS = GRASP + ["replicate", "passed", "fell", "final_distance", "steps", "decided_by", "verify_key"]


def shake_table(shakes: list[dict]) -> pd.DataFrame:
    """One row per shake test, sorted by grasp and replicate.

    shakes : verify result records with the task's label (``replicate`` absent: 1) and
        ``verify_key``."""
    rows = [{**{k: s.get(k) for k in SHAKE_COLUMNS}, "replicate": int(s.get("replicate", 1)),
             "scale": float(s["scale"]), "sample": int(s["sample"]), "passed": bool(s["passed"]),
             "fell": bool(s.get("fell", False))} for s in shakes]
    table = pd.DataFrame(rows, columns=SHAKE_COLUMNS)
    return table.sort_values(GRASP[:3] + ["cage", "hand", "replicate"], kind="stable").reset_index(drop=True)


def grasp_fractions(shakes: pd.DataFrame) -> pd.DataFrame:
    """Per grasp: ``shakes`` (R), ``shake_passes``, ``pass_fraction``, ``first`` (replicate 1's
    verdict) and ``majority`` (True / False, NaN for a tie)."""
    grouped = shakes.groupby(GRASP, sort=False)
    out = grouped["passed"].agg(shakes="size", shake_passes="sum").reset_index()
    out["shake_passes"] = out["shake_passes"].astype(int)
    out["pass_fraction"] = out["shake_passes"] / out["shakes"]
    first = shakes[shakes["replicate"] == 1].set_index(GRASP)["passed"]
    out["first"] = first.reindex(pd.MultiIndex.from_frame(out[GRASP])).to_numpy()
    if pd.isna(out["first"]).any():
        missing = out[pd.isna(out["first"])].iloc[0]
        raise ValueError(f"grasp {missing[GRASP].to_dict()} has no replicate 1 (Table I's shake)")
    twice = 2 * out["shake_passes"]
    out["majority"] = np.where(twice > out["shakes"], True, np.where(twice < out["shakes"], False, None))
    return out


def add_replicate_counts(results: pd.DataFrame, shakes: pd.DataFrame) -> pd.DataFrame:
    """``results`` (one row per grasp) with ``shakes`` and ``shake_passes`` (empty for rows
    without a grasp)."""
    fractions = grasp_fractions(shakes)[GRASP + ["shakes", "shake_passes"]]
    merged = results.merge(fractions, on=GRASP, how="left", validate="many_to_one")
    for column in ("shakes", "shake_passes"):
        merged[column] = merged[column].astype("Int64")
    return merged


def variance_split(fractions: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Per group of ``by``: grasps, mean pass fraction, and the single shake's variance
    components (module doc) ``within`` (between shakes of one grasp) and ``between``
    (between grasps), with ``within_share`` = within / (within + between) (NaN where a
    group's outcomes never vary)."""
    cells = []
    for key, cell in fractions.groupby(CELL, sort=False):
        p = cell["pass_fraction"].to_numpy(float)
        shakes = int(cell["shakes"].min())
        if shakes != int(cell["shakes"].max()) or shakes < 2:
            raise ValueError(f"cell {dict(zip(CELL, key))}: its grasps were shaken {sorted(set(cell['shakes']))} "
                             "times; the variance split needs the same R >= 2 for every grasp")
        within = shakes / (shakes - 1) * float(np.mean(p * (1 - p)))
        between = max(0.0, float(np.mean((p - p.mean()) ** 2)) - within / shakes)
        cells.append({**dict(zip(CELL, key)), "grasps": len(p), "mean": p.mean(), "within": within,
                      "between": between})
    cells = pd.DataFrame(cells)
    if by == CELL:
        out = cells
    else:
        out = cells.groupby(by, sort=False).agg(grasps=("grasps", "sum"), within=("within", "sum"),
                                                between=("between", "sum")).reset_index()
        means = fractions.groupby(by, sort=False)["pass_fraction"].mean()
        out["mean"] = means.reindex(pd.MultiIndex.from_frame(out[by]) if len(by) > 1 else out[by[0]]).to_numpy()
    total = out["within"] + out["between"]
    out["within_share"] = np.where(total > 0, out["within"] / total.where(total > 0, 1), np.nan)
    return out


def disagreement(shakes: pd.DataFrame) -> pd.DataFrame:
    """Per hand and cage: grasps, those whose R shakes do not all agree (``mixed``), and how
    often a single shake (``any_shake``) and replicate 1 (``first_shake``, Table I's
    verdict) disagree with the grasp's majority, as fractions of the shakes and grasps that
    have one."""
    fractions = grasp_fractions(shakes)
    rows = []
    for (hand, cage), group in fractions.groupby(["hand", "cage"], sort=False):
        decided = group[group["majority"].notna()]
        mine = shakes.merge(decided[GRASP + ["majority"]], on=GRASP)
        rows.append({"hand": hand, "cage": cage, "grasps": len(group),
                     "mixed": int(((group["shake_passes"] > 0) & (group["shake_passes"] < group["shakes"])).sum()),
                     "any_shake": float((mine["passed"] != mine["majority"].astype(bool)).mean())
                     if len(mine) else np.nan,
                     "first_shake": float((decided["first"].astype(bool) != decided["majority"].astype(bool)).mean())
                     if len(decided) else np.nan})
    return pd.DataFrame(rows)


def replicates_markdown(shakes: pd.DataFrame) -> str:
    """``replicates.md``: per hand and cage, agreement of single shakes with the majority and
    the variance split; then the cells where the split is most within grasps."""
    fractions = grasp_fractions(shakes)
    replicates = int(fractions["shakes"].max())
    split = variance_split(fractions, ["hand", "cage"]).merge(disagreement(shakes), on=["hand", "cage", "grasps"])
    order = split["hand"].map(lambda h: (h != "net", h))  # S2 before S1, the net first, then by name
    split = split.assign(_o=order).sort_values(["cage", "_o"], ascending=[False, True], kind="stable").drop(columns="_o")
    lines = [f"# Replicate shakes: every grasp shaken {replicates} times", "",
             f"Each grasp's {replicates} shake tests use independent random rotations (`verify.replicates: "
             f"{replicates}`); replicate 1 is Table I's verdict. *mixed*: grasps whose shakes do not all agree; "
             "*single shake vs majority*: how often one shake's verdict differs from the majority of the grasp's "
             f"{replicates} (every shake; replicate 1 alone); *within grasps*: the share of the single shake's variance "
             "in a cell that lies between shakes of one grasp rather than between the noisy samples' grasps "
             "(summed over the hand's cells; geocage/reporting/replicates.py).", "",
             "| hand | cage | grasps | mean pass fraction | mixed | single shake vs majority | replicate 1 vs majority "
             "| within grasps |", "|---|---|---|---|---|---|---|---|"]
    for r in split.itertuples(index=False):
        lines.append(f"| {r.hand} | {r.cage} | {r.grasps} | {100 * r.mean:.1f} % | {r.mixed} | "
                     f"{_percent(r.any_shake)} | {_percent(r.first_shake)} | {_percent(r.within_share)} |")
    all_disagree = float((shakes.merge(fractions[fractions['majority'].notna()][GRASP + ['majority']], on=GRASP)
                          .pipe(lambda m: (m["passed"] != m["majority"].astype(bool)).mean())))
    mixed = int(((fractions["shake_passes"] > 0) & (fractions["shake_passes"] < fractions["shakes"])).sum())
    lines += ["", f"Over all {len(fractions)} grasps: {mixed} mixed ({100 * mixed / len(fractions):.1f} %); a single "
              f"shake disagrees with the majority in {_percent(all_disagree)} of shakes.", ""]
    return "\n".join(lines)


def _percent(value) -> str:
    """A share as ``12.3 %``, ``–`` where it is undefined (None or NaN)."""
    return "–" if value is None or not np.isfinite(value) else f"{100 * value:.1f} %"
