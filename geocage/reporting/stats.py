"""Two-sample tests for the reports: our success counts against the paper's, and paired runs.

Every test is scipy's or statsmodels'; nothing here computes a p-value by hand.

* **Per cell** (one hand, cage, object and scale): Fisher's exact test, two-sided, of our
  passes out of n against the paper's, whose rates are read as passes out of
  ``PAPER_SAMPLES`` = 10 (its K); Benjamini–Hochberg across the cells of a table
  (``q``: the adjusted p-values).
* **Per hand and cage, pooled over cells**: the Cochran–Mantel–Haenszel test stratified
  by cell (statsmodels' ``StratifiedTable.test_null_odds``: asymptotic, with its
  continuity correction), with the Mantel–Haenszel pooled odds ratio (ours against the
  paper's) and the Breslow–Day test of a common odds ratio (``test_equal_odds``): where it
  is small, the cells differ in both directions and the pooled figures hide that.
* **Expected by chance**: how many cells Fisher's test would find at p < 0.05 if none
  truly differed, each cell's pooled rate taken as the truth (Fisher's test is discrete:
  far fewer than 0.05 per cell where a rate is near 0 or 1).
* **Paired runs** (the same grasps under two settings, or on two hosts): McNemar's exact
  test on the discordant pairs.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

PAPER_SAMPLES = 10  # the paper's K: every rate of its Table I is passes / 10
ALPHA = 0.05


def p_text(p: float) -> str:
    """A p-value as the reports print it: 3 decimals, ``< 0.001`` below, ``–`` if undefined."""
    if p is None or not np.isfinite(p):
        return "–"
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def fisher_p(ours_passes: int, ours_n: int, other_passes: int, other_n: int) -> float:
    """Two-sided Fisher exact p-value of passes / n on both sides."""
    from scipy.stats import fisher_exact

    table = [[ours_passes, ours_n - ours_passes], [other_passes, other_n - other_passes]]
    return float(fisher_exact(table, alternative="two-sided").pvalue)


def benjamini_hochberg(p: np.ndarray) -> np.ndarray:
    """Benjamini–Hochberg adjusted p-values (q) of ``p`` (NaN entries stay NaN and are not counted)."""
    from statsmodels.stats.multitest import multipletests

    p = np.asarray(p, dtype=float)
    q = np.full_like(p, np.nan)
    finite = np.isfinite(p)
    if finite.any():
        q[finite] = multipletests(p[finite], method="fdr_bh")[1]
    return q


def hand_columns(table: pd.DataFrame) -> list[str]:
    """The success columns (``<hand>_<cage>``) of a table1.csv, S2 first, in the table's order."""
    return [c for c in table.columns if c.endswith(("_S2", "_S1")) and f"{c}_n" in table.columns]


def table_counts(table: pd.DataFrame) -> pd.DataFrame:
    """Passes and trials per cell (hand, cage, object, scale) of a table1.csv."""
    rows = []
    for column in hand_columns(table):
        hand, cage = column.rsplit("_", 1)
        for _, row in table.iterrows():
            n = row[f"{column}_n"]
            if pd.notna(row[column]) and pd.notna(n) and n > 0:
                rows.append({"hand": hand, "cage": cage, "object": row["object"], "scale": float(row["scale"]),
                             "ours": int(round(row[column] * row[f"{column}_n"])), "n": int(row[f"{column}_n"])})
    return pd.DataFrame(rows, columns=["hand", "cage", "object", "scale", "ours", "n"])


def verdict_counts(verdicts: pd.DataFrame, column: str) -> pd.DataFrame:
    """Passes (of boolean ``column``) and trials per cell of per-grasp rows."""
    grouped = verdicts.groupby(["hand", "cage", "object", "scale"], sort=False)[column]
    out = grouped.agg(ours="sum", n="size").reset_index()
    out["ours"] = out["ours"].astype(int)
    out["scale"] = out["scale"].astype(float)
    return out


def cell_tests(table: pd.DataFrame, paper: pd.DataFrame, paper_samples: int = PAPER_SAMPLES) -> pd.DataFrame:
    """:func:`against_paper` of a table1.csv's cells."""
    return against_paper(table_counts(table), paper, paper_samples)


def against_paper(counts: pd.DataFrame, paper: pd.DataFrame, paper_samples: int = PAPER_SAMPLES) -> pd.DataFrame:
    """One row per cell of ``counts`` (hand, cage, object, scale, ours, n) that the paper has:
    its passes (rate x ``paper_samples``), Fisher's p, Benjamini–Hochberg q over these
    cells, and ``direction`` (``above`` / ``below`` / ``equal``: ours against the paper's rate).

    paper : data/paper/table1.csv (a rate per ``<hand>_<cage>`` column, object and scale)."""
    rows = []
    by_cell = {(r["object"], float(r["scale"])): r for _, r in paper.iterrows()}
    for r in counts.itertuples(index=False):
        column, row = f"{r.hand}_{r.cage}", by_cell.get((r.object, float(r.scale)))
        if row is None or column not in paper.columns or pd.isna(row[column]):
            continue
        paper_passes = int(round(row[column] * paper_samples))
        if abs(paper_passes - row[column] * paper_samples) > 1e-6:
            raise ValueError(f"the paper's {column} at {r.object}, scale {r.scale:g} is {row[column]}: not a "
                             f"count out of {paper_samples}")
        rows.append({**r._asdict(), "paper": paper_passes, "paper_n": paper_samples,
                     "p": fisher_p(r.ours, r.n, paper_passes, paper_samples)})
    cells = pd.DataFrame(rows, columns=["hand", "cage", "object", "scale", "ours", "n", "paper", "paper_n", "p"])
    cells["q"] = benjamini_hochberg(cells["p"].to_numpy())
    ours_rate, paper_rate = cells["ours"] / cells["n"], cells["paper"] / cells["paper_n"]
    cells["direction"] = np.where(ours_rate > paper_rate, "above", np.where(ours_rate < paper_rate, "below", "equal"))
    return cells


def cmh(strata: list[np.ndarray]) -> tuple[float, float]:
    """(p, pooled odds ratio) of the Cochran–Mantel–Haenszel test (asymptotic, with its
    continuity correction) over 2 x 2 tables ``[[passes_a, fails_a], [passes_b, fails_b]]``;
    NaN where no stratum varies."""
    tables = _stratified(strata)
    if tables is None:
        return float("nan"), float("nan")
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(tables.test_null_odds(correction=True).pvalue), float(tables.oddsratio_pooled)


def equal_odds_p(strata: list[np.ndarray]) -> float:
    """Breslow–Day p-value of a common odds ratio across the strata (small: the cells
    differ in different directions, and a pooled odds ratio does not describe them)."""
    tables = _stratified(strata)
    if tables is None or len(tables.table.shape) < 3 or tables.table.shape[2] < 2:
        return float("nan")
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(tables.test_equal_odds(adjust=False).pvalue)


def _stratified(strata: list[np.ndarray]):
    """statsmodels' StratifiedTable of the strata whose margins are not zero, or None."""
    from statsmodels.stats.contingency_tables import StratifiedTable

    informative = [np.asarray(t, dtype=float) for t in strata if (t.sum(axis=0) > 0).all() and
                   (t.sum(axis=1) > 0).all()]
    return StratifiedTable(informative) if informative else None


def pooled_tests(cells: pd.DataFrame, by=("hand", "cage")) -> pd.DataFrame:
    """Per group of ``by`` (default: hand and cage) of :func:`cell_tests`' rows: passes and
    trials on both sides, the CMH p stratified by cell, and the pooled odds ratio."""
    rows = []
    for key, group in cells.groupby(list(by), sort=False):
        strata = [np.array([[r.ours, r.n - r.ours], [r.paper, r.paper_n - r.paper]]) for r in group.itertuples()]
        p, odds = cmh(strata)
        rows.append({**dict(zip(by, key if isinstance(key, tuple) else (key,))), "cells": len(group),
                     "ours": int(group["ours"].sum()), "n": int(group["n"].sum()),
                     "paper": int(group["paper"].sum()), "paper_n": int(group["paper_n"].sum()), "p": p,
                     "odds_ratio": odds, "equal_odds_p": equal_odds_p(strata),
                     "above": int((group["direction"] == "above").sum()) if "direction" in group else 0,
                     "below": int((group["direction"] == "below").sum()) if "direction" in group else 0})
    return pd.DataFrame(rows)


def verdicts(values, what: str = "verdicts") -> np.ndarray:
    """Pass / fail values as a bool array; anything but booleans (a blank, a string) is an
    error naming ``what``, never silently a pass."""
    array = np.asarray(values)
    if array.dtype != bool:
        raise ValueError(f"{what}: expected True/False verdicts, got {array.dtype} values such as "
                         f"{array.ravel()[:3].tolist()}")
    return array


def expected_false_positives(cells: pd.DataFrame, alpha: float = ALPHA) -> float:
    """Expected number of cells at Fisher p < ``alpha`` if every cell's two sides shared the
    cell's pooled rate: the sum over cells of P(p < alpha) under that binomial null."""
    from scipy.stats import binom

    total, cache = 0.0, {}
    for r in cells.itertuples(index=False):
        rate = (r.ours + r.paper) / (r.n + r.paper_n)
        key = (r.n, r.paper_n)
        if key not in cache:  # which (a, b) reject, for these sample sizes
            cache[key] = np.array([[fisher_p(a, r.n, b, r.paper_n) < alpha for b in range(r.paper_n + 1)]
                                   for a in range(r.n + 1)])
        probability = np.outer(binom.pmf(np.arange(r.n + 1), r.n, rate),
                               binom.pmf(np.arange(r.paper_n + 1), r.paper_n, rate))
        total += float(probability[cache[key]].sum())
    return total


def mcnemar_test(a, b) -> dict:
    """McNemar's exact test of paired verdicts ``a`` and ``b`` (booleans, one per grasp):
    grasps, passes of each, ``a_only`` and ``b_only`` (the discordant pairs) and p."""
    from statsmodels.stats.contingency_tables import mcnemar

    a, b = verdicts(a, "the first of two paired columns"), verdicts(b, "the second of two paired columns")
    if a.shape != b.shape:
        raise ValueError(f"paired verdicts of different lengths: {a.shape} and {b.shape}")
    a_only, b_only = int((a & ~b).sum()), int((~a & b).sum())
    table = np.array([[int((a & b).sum()), a_only], [b_only, int((~a & ~b).sum())]])
    p = float(mcnemar(table, exact=True).pvalue) if a_only + b_only else 1.0
    return {"grasps": int(a.size), "a": int(a.sum()), "b": int(b.sum()), "a_only": a_only, "b_only": b_only, "p": p}


def paired_tests(verdicts: pd.DataFrame, a: str, b: str, by=("hand", "cage")) -> pd.DataFrame:
    """:func:`mcnemar_test` of columns ``a`` and ``b`` of ``verdicts`` (one row per grasp) per
    group of ``by``, then over all rows (``hand`` = ``all``)."""
    rows = []
    for key, group in verdicts.groupby(list(by), sort=False):
        rows.append({**dict(zip(by, key if isinstance(key, tuple) else (key,))),
                     **mcnemar_test(group[a], group[b])})
    rows.append({**{name: "all" for name in by}, **mcnemar_test(verdicts[a], verdicts[b])})
    return pd.DataFrame(rows)
