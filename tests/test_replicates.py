"""Replicate shakes: the graph's tasks and keys, and the variance split (geocage.reporting.replicates)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from conftest import write_params

from geocage.reporting.replicates import disagreement, grasp_fractions, shake_table, variance_split
from geocage.workflow.graph import build_graph
from geocage.workflow.params import load_params
from geocage.workflow.selection import parse_where, select


def _graph(tmp_path, replicates: int):
    tmp_path.mkdir(parents=True, exist_ok=True)
    params = write_params(tmp_path, ["cup"], samples=2, extra={"verify": {"replicates": replicates},
                                                               "hands": {"S2": ["net"], "S1": ["net"]}})
    loaded, base = load_params(params)
    return build_graph(loaded, base)


def test_replicate_one_is_the_task_of_a_run_without_replicates(tmp_path):
    one, three = _graph(tmp_path / "a", 1), _graph(tmp_path / "b", 3)
    assert all("replicate" not in t.label for t in one)
    keys_one = {t.key for t in one if t.stage != "aggregate"}
    first = {t.key for t in three if t.stage != "aggregate" and "replicate" not in t.label}
    assert first == keys_one  # every task of R = 1 is a task of R = 3, keys and all
    extra = [t for t in three if "replicate" in t.label]
    assert len(extra) == 2 * sum(t.stage == "verify" for t in one) and {t.stage for t in extra} == {"verify"}
    seeds = [t.params["seed"] for t in three if t.stage == "verify"]
    assert len(set(seeds)) == len(seeds)  # every shake its own rotations
    assert all("replicates" not in t.params for t in three)
    assert len({t.name for t in three}) == len(three)


def test_where_selects_a_replicate(tmp_path):
    three = _graph(tmp_path, 3)
    chosen = select(three, until="verify", where=parse_where("replicate=1"))
    verify = [t for t in chosen if t.stage == "verify"]
    assert verify and all("replicate" not in t.label for t in verify)
    second = [t for t in select(three, until="verify", where=parse_where("replicate=2")) if t.stage == "verify"]
    assert second and all(t.label["replicate"] == 2 for t in second)
    with pytest.raises(ValueError, match="no task has replicate 4"):
        select(three, until="verify", where=parse_where("replicate=4"))


def _shakes(outcomes: dict) -> pd.DataFrame:
    """{(sample, hand): [verdicts of replicates 1..R]} as shake_table rows (one cell per hand)."""
    rows = []
    for (sample, hand), verdicts in outcomes.items():
        rows += [{"object": "cup", "scale": 1, "sample": sample, "hand": hand, "cage": "S2", "replicate": r + 1,
                  "passed": v} for r, v in enumerate(verdicts)]
    return shake_table(rows)


def test_variance_components_are_the_one_way_anova_estimates():
    shakes = _shakes({(1, "a"): [1, 1, 0, 1, 1], (2, "a"): [0, 0, 0, 0, 1], (3, "a"): [1, 1, 1, 1, 1],
                      (1, "b"): [1, 1, 1, 1, 1], (2, "b"): [0, 0, 0, 0, 0]})
    fractions = grasp_fractions(shakes)
    cells = variance_split(fractions, ["hand", "cage", "object", "scale"]).set_index("hand")
    p = np.array([0.8, 0.2, 1.0])
    within = 5 / 4 * np.mean(p * (1 - p))
    assert cells.loc["a", "within"] == pytest.approx(within)
    assert cells.loc["a", "between"] == pytest.approx(np.var(p) - within / 5)
    assert cells.loc["b", "within"] == 0 and cells.loc["b", "between"] == pytest.approx(0.25)
    assert cells.loc["b", "within_share"] == 0  # shakes agree, grasps differ
    agree = disagreement(shakes).set_index("hand")
    assert agree.loc["a", "mixed"] == 2 and agree.loc["b", "mixed"] == 0
    assert agree.loc["a", "any_shake"] == pytest.approx(2 / 15)  # one dissent in each mixed grasp
    assert agree.loc["a", "first_shake"] == 0 and agree.loc["b", "any_shake"] == 0


def test_variance_components_are_unbiased():
    """Grasps that all pass with probability 1/2: everything is within grasps (the plug-in
    p_k (1 - p_k) would put a fifth of it between them at R = 5)."""
    rng = np.random.default_rng(3)
    outcomes = {(k, f"cell{c}"): list(rng.random(5) < 0.5) for c in range(300) for k in range(10)}
    cells = variance_split(grasp_fractions(_shakes(outcomes)), ["hand", "cage", "object", "scale"])
    assert cells["within"].mean() == pytest.approx(0.25, abs=0.01)
    assert cells["between"].mean() < 0.01


def test_unequal_or_missing_shakes_are_refused():
    with pytest.raises(ValueError, match="no replicate 1"):
        grasp_fractions(_shakes({(1, "a"): [1, 0]}).query("replicate == 2"))
    uneven = _shakes({(1, "a"): [1, 0, 1], (2, "a"): [1, 0]})
    with pytest.raises(ValueError, match="the same R >= 2"):
        variance_split(grasp_fractions(uneven), ["hand", "cage", "object", "scale"])


def test_a_tie_has_no_majority():
    fractions = grasp_fractions(_shakes({(1, "a"): [1, 0], (2, "a"): [1, 1]}))
    assert fractions["majority"].isna().tolist() == [True, False]
