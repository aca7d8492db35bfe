"""Shake test against caging certificate: the certify stage's columns of ``results.csv``,
the agreement table of ``reports/certificate.md`` and its plot.

Per grasp the shake test says ``passed`` (the object stayed in the hand, friction 1) and the
certificate says ``escaped`` (a collision-free path takes the object out of the fixed hand:
a proof) or ``no_escape_found`` (none within the budget: evidence of a cage). The four
combinations, per hand and cage:

* ``caged``: shake passes, no escape found: held, and as far as the search can tell caged;
* ``friction_or_gravity``: shake passes but an escape exists: held by friction, or by
  gravity pressing the object into an open hand; the escape-energy bound says how high the
  object would have to be lifted;
* ``escaped``: both fail: the object falls out, and a way out exists;
* ``caged_but_dropped``: shake fails although no escape was found: the budget was too short
  to find one, or the simulation let the object through (penetration, tunnelling).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

CERTIFICATE_COLUMNS = ("certificate", "escape_lift", "escape_lift_fraction", "certify_key")
CATEGORIES = ("caged", "friction_or_gravity", "escaped", "caged_but_dropped")


def add_certificates(results: pd.DataFrame, certificates: list[dict]) -> pd.DataFrame:
    """``results`` (rows per grasp, from geocage.reporting.tables.results_table) with the certificate's
    columns: ``certificate`` (outcome, empty without one), ``escape_lift`` (m, the
    escape-energy bound), ``escape_lift_fraction`` (of the object's bounding diameter) and
    ``certify_key`` (the artefact folder data/derived/certify/<key>/)."""
    table = results.copy()
    columns = {name: [] for name in CERTIFICATE_COLUMNS}
    by_task = {(c["object"], float(c["scale"]), int(c["sample"]), c["hand"], c["cage"], c.get("ranking", ""),
                c.get("rank", 1)): c for c in certificates}
    for row in table.itertuples(index=False):
        c = by_task.get((row.object, float(row.scale), int(row.sample), row.hand, row.cage, row.ranking, row.rank), {})
        columns["certificate"].append(c.get("outcome", ""))
        columns["escape_lift"].append(c.get("lift"))
        columns["escape_lift_fraction"].append(c.get("lift_fraction"))
        columns["certify_key"].append(c.get("certify_key", ""))
    for name, values in columns.items():
        table[name] = values
    return table


def categorise(results: pd.DataFrame) -> pd.Series:
    """One of CATEGORIES per row with both verdicts (others: NaN)."""
    has = results["certificate"].isin(("escaped", "no_escape_found")) & results["hand"].astype(bool)
    passed = results["passed"].astype(bool)
    escaped = results["certificate"] == "escaped"
    out = pd.Series(np.nan, index=results.index, dtype=object)
    out[has & passed & ~escaped] = "caged"
    out[has & passed & escaped] = "friction_or_gravity"
    out[has & ~passed & escaped] = "escaped"
    out[has & ~passed & ~escaped] = "caged_but_dropped"
    return out


def _auc(positive: np.ndarray, negative: np.ndarray) -> float:
    """P(a value of ``positive`` > one of ``negative``), ties counting half (Mann-Whitney)."""
    if len(positive) == 0 or len(negative) == 0:
        return float("nan")
    diff = positive[:, None] - negative[None, :]
    return float(((diff > 0).sum() + 0.5 * (diff == 0).sum()) / diff.size)


def agreement_table(results: pd.DataFrame) -> pd.DataFrame:
    """Per hand and cage (and ``all``): grasps with both verdicts, the count of each category,
    ``agreement`` (caged + escaped, share), ``floor_escapes`` (share of the shake failures
    that dropped the object, on the floor or out of the hand's reach for good, for which an
    escape was found), ``lift_auc`` (over the grasps with
    an escape: the chance that one the shake test held needs a higher lift than one it
    dropped; 0.5 = the bound says nothing about shake success) and the median lift (m) of
    held and dropped grasps with an escape."""
    frame = results.assign(category=categorise(results)).dropna(subset=["category"])
    rows = []
    groups = [((hand, cage), group) for (hand, cage), group in frame.groupby(["hand", "cage"], sort=True)]
    groups.append((("all", ""), frame))
    for (hand, cage), group in groups:
        counts = group["category"].value_counts()
        n = int(len(group))
        row = {"hand": hand, "cage": cage, "n": n, **{name: int(counts.get(name, 0)) for name in CATEGORIES}}
        row["agreement"] = (row["caged"] + row["escaped"]) / n if n else float("nan")
        # dropped: on the floor, or below the hand's reach for good (verify's early stop: it can
        # only fall to the floor)
        dropped = group["fell"].astype(bool) | group["decided_by"].isin(("floor", "reach"))
        floor = group[~group["passed"].astype(bool) & dropped]
        row["floor_failures"] = int(len(floor))
        row["floor_escapes"] = float((floor["certificate"] == "escaped").mean()) if len(floor) else float("nan")
        escaped = group[group["certificate"] == "escaped"]
        held = escaped.loc[escaped["passed"].astype(bool), "escape_lift"].astype(float).to_numpy()
        dropped = escaped.loc[~escaped["passed"].astype(bool), "escape_lift"].astype(float).to_numpy()
        row["lift_auc"] = _auc(held, dropped)
        row["median_lift_held"] = float(np.median(held)) if len(held) else float("nan")
        row["median_lift_dropped"] = float(np.median(dropped)) if len(dropped) else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)


def certificate_markdown(table: pd.DataFrame, max_checks: int | None = None) -> str:
    """``reports/certificate.md``: the agreement table with its legend."""
    budget = (f" (force rollouts, then OMPL within {max_checks:,} state checks per grasp)"
              if max_checks is not None else "")
    lines = [
        "# Shake test against caging certificate",
        "",
        f"Per grasp, the shake test (friction 1, as the paper) and the escape-path search{budget} "
        "(geocage/sim/escape.py). **caged**: held, no escape found; **friction/gravity**: held, but a "
        "collision-free way out exists (a friction grasp, or the object resting in an open hand); "
        "**escaped**: dropped, and a way out exists; **caged but dropped**: dropped although no "
        "escape was found. Dropped, escape found: of the grasps whose object the shake test dropped "
        "(on the floor, or below the hand's reach for good, where verify stops), the share for "
        "which an escape was found. Lift AUC: among grasps with an escape, the chance that one "
        "the shake test held needs a higher escape lift (the escape-energy bound) than one it "
        "dropped (0.5: no relation). Lifts in mm (medians over grasps with an escape).",
        "",
        "| hand | cage | n | caged | friction/gravity | escaped | caged but dropped | agreement | "
        "dropped, escape found | lift AUC | median lift, held | median lift, dropped |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def number(value, scale=1.0, digits=2):
        return "–" if value is None or not np.isfinite(value) else f"{value * scale:.{digits}f}"

    for row in table.itertuples(index=False):
        floor = f"{number(row.floor_escapes, 100, 0)} % of {row.floor_failures}" if row.floor_failures else "–"
        lines.append(f"| {row.hand} | {row.cage} | {row.n} | {row.caged} | {row.friction_or_gravity} | "
                     f"{row.escaped} | {row.caged_but_dropped} | {number(row.agreement, 100, 0)} % | {floor} | "
                     f"{number(row.lift_auc)} | {number(row.median_lift_held, 1000, 1)} | "
                     f"{number(row.median_lift_dropped, 1000, 1)} |")
    return "\n".join(lines) + "\n"


def plot_certificates(table: pd.DataFrame, path) -> None:
    """Stacked shares of the four categories per hand and cage."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = table[table["hand"] != "all"]
    labels = [f"{r.hand}\n{r.cage}" for r in rows.itertuples(index=False)]
    colours = {"caged": "#2b8a3e", "friction_or_gravity": "#f59f00", "escaped": "#868e96",
               "caged_but_dropped": "#c92a2a"}
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(rows) + 2), 3.6), constrained_layout=True)
    bottom = np.zeros(len(rows))
    for name in CATEGORIES:
        share = rows[name].to_numpy(dtype=float) / np.maximum(rows["n"].to_numpy(dtype=float), 1)
        ax.bar(labels, share, bottom=bottom, color=colours[name], label=name.replace("_", " "))
        bottom += share
    ax.set_ylabel("share of grasps")
    ax.set_ylim(0, 1)
    ax.legend(ncol=4, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, 1.16), frameon=False)
    ax.tick_params(axis="x", labelsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)
