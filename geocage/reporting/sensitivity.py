"""The shake test's sensitivity to its unstated parameters: the variants, derived verdicts, the fit on the net.

The paper fixes the shake test's 10 motions of 100 steps and friction 1, not how far a
motion turns the hand, how fast, nor the distance that counts as "still within a small
distance of the hand". :func:`variants` lists the sweep around the params' values
(``benchmarks/shake_sensitivity.py`` runs it); :func:`with_derived` adds the verdicts at
other success distances, which need no simulation (:func:`verdict_at_distance`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

LABELS = ["object", "scale", "sample", "hand", "cage"]
ANGLES_DEG = (15, 30, 45, 60, 90)
SPEEDS = (math.pi / 2, math.pi, 2 * math.pi)
DISTANCES_MM = (5, 15, 30)


@dataclass(frozen=True)
class Variant:
    """One point of the sweep: ``parameter`` at ``value`` (in the unit shown), the others as in the params."""

    name: str
    parameter: str  # "angle" (deg) | "angular_speed" (rad/s) | "distance_threshold" (mm)
    value: float
    overrides: tuple[str, ...]  # -P strings; () for the params as they are
    derived_from: str | None = None  # a simulated variant whose results give this one's verdicts

    def as_dict(self) -> dict:
        return {"name": self.name, "parameter": self.parameter, "value": self.value,
                "overrides": list(self.overrides), "derived_from": self.derived_from}


def variants(verify: dict) -> list[Variant]:
    """The sweep around ``verify`` (the params' verify section as a dict): the params
    themselves (``base``), each rotation angle of :data:`ANGLES_DEG`, angular speed of
    :data:`SPEEDS` and success distance of :data:`DISTANCES_MM` that differs from the
    params', the other two as they are. A speed too slow for the angle to fit in
    ``steps_per_motion`` steps gets as many steps per motion as the turn needs."""
    angle, speed = verify["angle"], verify["angular_speed"]
    step, steps = verify["time_step"], verify["steps_per_motion"]
    threshold_mm = verify["distance_threshold"] * 1000.0
    out = [Variant("base", "params", 0.0, ())]

    def fitted(overrides: list[str], turn: float, rate: float) -> tuple[str, ...]:
        needed = math.ceil(turn / rate / step - 1e-9)  # steps the turn takes
        return tuple(overrides + ([f"verify.steps_per_motion={needed}"] if needed > steps else []))

    for degrees in ANGLES_DEG:
        turn = math.radians(degrees)
        if not math.isclose(turn, angle, rel_tol=1e-9):
            out.append(Variant(f"angle_{degrees}", "angle", float(degrees),
                               fitted([f"verify.angle={turn!r}"], turn, speed)))
    for value in SPEEDS:
        if not math.isclose(value, speed, rel_tol=1e-9):
            out.append(Variant(f"speed_{value / math.pi:g}pi", "angular_speed", value,
                               fitted([f"verify.angular_speed={value!r}"], angle, value)))
    for millimetres in DISTANCES_MM:
        if not math.isclose(millimetres, threshold_mm, rel_tol=1e-9):
            out.append(Variant(f"distance_{millimetres}mm", "distance_threshold", float(millimetres),
                               (f"verify.distance_threshold={millimetres / 1000.0!r}",), derived_from="base"))
    return out


def verdict_at_distance(fell: np.ndarray, final_distance: np.ndarray, decided_by: np.ndarray,
                        threshold: float, recorded_threshold: float) -> np.ndarray:
    """Verdicts at success distance ``threshold`` (m) from a run at ``recorded_threshold``.

    The pass rule is ``not fell and final_distance <= threshold``, and the motions do not
    depend on the threshold, so a run that simulated every step (``decided_by == "end"``)
    or stopped when the object touched the floor ("floor": failed at any threshold) gives
    the verdict at any threshold exactly; ``final_distance`` is exact however large
    (``geocage.sim.physics.closest_distance``). A run stopped because the object was below
    the hand's reach for good ("reach") had its top more than ``2 * recorded_threshold``
    below every point the hand can reach and could not rise (``geocage.sim.shake``), so it
    ends farther than ``2 * recorded_threshold - drift`` from the hand, the drift of the
    hand's hold from its target being a fraction of a millimetre (0.26 mm the largest
    ``benchmarks/bench_verify.py`` saw): it fails at every threshold up to
    ``2 * recorded_threshold`` (exactly, but for a window of that drift at the top). Beyond
    that the verdict cannot be derived: ValueError.

    Arrays of shape (n,); ``final_distance`` NaN where there is no hand.
    """
    if threshold > 2.0 * recorded_threshold:
        raise ValueError(f"a success distance of {threshold} m cannot be derived from a run at "
                         f"{recorded_threshold} m (at most twice it): simulate it")
    fell = np.asarray(fell, dtype=bool)
    distance = np.asarray(final_distance, dtype=np.float64)
    decided = np.asarray(decided_by, dtype=object)
    held = (decided == "end") & ~fell & np.isfinite(distance) & (distance <= threshold)
    return held


def with_derived(simulated: pd.DataFrame, sweep: list[Variant], distance_threshold: float) -> pd.DataFrame:
    """``simulated`` (one row per simulated variant and grasp: ``variant``, LABELS, passed, fell,
    final_distance, decided_by, steps) with the derived variants' rows added (their ``steps``
    those of the run they come from), and a ``derived`` column; sorted by variant order and label.
    ``distance_threshold``: the params' success distance, m."""
    order = {v.name: i for i, v in enumerate(sweep)}
    frames = [simulated.assign(derived=False)]
    for variant in sweep:
        if variant.derived_from is None:
            continue
        source = simulated[simulated["variant"] == variant.derived_from]
        if source.empty:
            raise ValueError(f"{variant.name} is derived from {variant.derived_from}, which has no rows")
        recorded = _threshold_of(sweep, variant.derived_from, distance_threshold)
        threshold = variant.value / 1000.0
        passed = verdict_at_distance(source["fell"], source["final_distance"].astype(float), source["decided_by"],
                                     threshold, recorded)
        frames.append(source.assign(variant=variant.name, passed=passed, derived=True))
    out = pd.concat(frames, ignore_index=True)
    out["_order"] = out["variant"].map(order)
    out = out.sort_values(["_order", "object", "scale", "sample", "hand", "cage"], kind="stable")
    return out.drop(columns="_order").reset_index(drop=True)


def _threshold_of(sweep: list[Variant], name: str, distance_threshold: float) -> float:
    """The success distance (m) a simulated variant ran at: its override, or the params' ``distance_threshold``."""
    variant = next(v for v in sweep if v.name == name)
    for text in variant.overrides:
        key, _, value = text.partition("=")
        if key == "verify.distance_threshold":
            return float(value)
    return float(distance_threshold)


# ------------------------------------------------------------------------------ analysis

ARTICULATED = ("hexapus", "two_finger", "schunk_sdh", "anthropomorphic")


def base_values(verify: dict) -> dict[str, float]:
    """The params' value of each swept parameter, in the sweep's units (deg, rad/s, mm)."""
    return {"angle": math.degrees(verify["angle"]), "angular_speed": verify["angular_speed"],
            "distance_threshold": verify["distance_threshold"] * 1000.0}


def sweep_axes(sweep: list[Variant], base: dict[str, float]) -> dict[str, list[tuple[float, str]]]:
    """Per swept parameter, its (value, variant name) points in increasing value, the params' own
    value (``base``: :func:`base_values`) being the ``base`` run."""
    axes: dict[str, list[tuple[float, str]]] = {name: [(value, "base")] for name, value in base.items()}
    for variant in sweep:
        if variant.parameter in axes:
            axes[variant.parameter].append((variant.value, variant.name))
    return {name: sorted(points) for name, points in axes.items()}


def success_table(verdicts: pd.DataFrame) -> pd.DataFrame:
    """Per variant, hand and cage: passes, n (grasps), the rate and its 95 % Wilson interval."""
    from geocage.reporting.tables import rates

    return rates(verdicts, ["variant", "hand", "cage"], "passed")


def cell_status(verdicts: pd.DataFrame, paper: pd.DataFrame) -> pd.DataFrame:
    """Per variant and cell the paper has (hand, cage, object, scale): our passes of n, the
    paper's of 10, Fisher's p (:func:`geocage.reporting.stats.against_paper`, BH within the
    variant) and ``at_least_paper`` (our rate >= the paper's)."""
    from geocage.reporting.stats import against_paper, verdict_counts

    frames = []
    for name, group in verdicts.groupby("variant", sort=False):
        cells = against_paper(verdict_counts(group, "passed"), paper)
        cells["at_least_paper"] = cells["ours"] / cells["n"] >= cells["paper"] / cells["paper_n"]
        frames.append(cells.assign(variant=name))
    return pd.concat(frames, ignore_index=True)


def flips(cells: pd.DataFrame, variant: str, reference: str = "base") -> pd.DataFrame:
    """The cells whose ``at_least_paper`` differs between ``variant`` and ``reference``: labels,
    both sides' passes and the paper's."""
    keys = ["hand", "cage", "object", "scale"]
    a = cells[cells["variant"] == reference][keys + ["ours", "n", "paper", "at_least_paper"]]
    b = cells[cells["variant"] == variant][keys + ["ours", "at_least_paper"]]
    joined = a.merge(b, on=keys, suffixes=("", "_variant"), how="inner")
    changed = joined[joined["at_least_paper"] != joined["at_least_paper_variant"]]
    return changed.reset_index(drop=True)[keys + ["ours", "ours_variant", "n", "paper"]]


def _log_likelihood(paper_passes: np.ndarray, paper_n: int, ours: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Binomial log-likelihood of the paper's counts (cells,) under our rates, smoothed as
    (k + 1/2) / (n + 1) so that a 0 or 1 of ours does not make a count impossible; ``ours``
    may carry leading axes (..., cells); summed over the cells."""
    rate = (ours + 0.5) / (n + 1.0)
    return (paper_passes * np.log(rate) + (paper_n - paper_passes) * np.log1p(-rate)).sum(axis=-1)


@dataclass
class NetFit:
    """The fit of one swept parameter on the net's cells (:func:`net_fit`)."""

    parameter: str
    values: list[float]  # the grid, increasing
    names: list[str]  # the variant of each value
    base: float  # the params' value
    log_likelihood: list[float]  # per value
    best: float  # the value of the largest log-likelihood
    interval: tuple[float, float]  # 95 % bootstrap percentile interval of the best value
    best_share: dict[float, float]  # per value: the share of resamples in which it is best
    gain: float  # log-likelihood of the best value minus that of the base
    gain_interval: tuple[float, float]  # 95 % bootstrap interval of that gain
    gain_positive: float  # share of resamples in which the best value beats the base
    cells: int
    resamples: int

    @property
    def clearly_better(self) -> bool:
        """The stated test: the best value differs from the base, the base lies outside the best
        value's 95 % interval, and the gain's 95 % interval lies above 0."""
        return (self.best != self.base and not self.interval[0] <= self.base <= self.interval[1]
                and self.gain_interval[0] > 0)


def net_fit(verdicts: pd.DataFrame, paper: pd.DataFrame, axis: list[tuple[float, str]], base: float,
            parameter: str, *, hand: str = "net", resamples: int = 2000, seed: int = 0) -> NetFit:
    """Fit one parameter's value to the paper's cells of ``hand`` (every cage, object and scale).

    Criterion: the binomial log-likelihood of the paper's passes (of 10 per cell) under our
    per-cell rate at that value (:func:`_log_likelihood`), largest wins, over the simulated grid
    ``axis`` ((value, variant) pairs). Interval: a bootstrap that resamples our grasps within
    each cell (the same samples at every value, so the values stay paired) and the paper's
    counts as binomial draws at its rates, ``resamples`` times, the best value found anew
    each time: its 2.5 and 97.5 % quantiles; and the gain of the full data's best value
    over ``base`` in the same resamples."""
    from geocage.reporting.stats import PAPER_SAMPLES

    values = [v for v, _ in axis]
    names = [name for _, name in axis]
    rows = verdicts[verdicts["hand"] == hand]
    if paper is None or rows.empty:
        raise ValueError(f"no {hand} grasps to fit on")
    cell_keys = ["cage", "object", "scale"]
    cells = rows[rows["variant"] == names[0]][cell_keys].drop_duplicates().sort_values(cell_keys)
    paper_by = {(r["object"], float(r["scale"])): r for _, r in paper.iterrows()}
    grids, paper_passes = [], []
    for cage, obj, scale in cells.itertuples(index=False):
        column, row = f"{hand}_{cage}", paper_by.get((obj, float(scale)))
        if row is None or column not in paper.columns or pd.isna(row[column]):
            continue
        cell = rows[(rows["cage"] == cage) & (rows["object"] == obj) & (rows["scale"] == scale)]
        grid = np.stack([cell[cell["variant"] == name].sort_values("sample")["passed"].to_numpy(dtype=float)
                         for name in names])  # (values, samples)
        grids.append(grid)
        paper_passes.append(int(round(row[column] * PAPER_SAMPLES)))
    if not grids:
        raise ValueError(f"the paper has none of the {hand}'s cells")
    paper_passes = np.array(paper_passes)
    n = np.array([g.shape[1] for g in grids], dtype=float)
    ours = np.stack([g.sum(axis=1) for g in grids], axis=-1)  # (values, cells)
    likelihood = _log_likelihood(paper_passes, PAPER_SAMPLES, ours, n)
    best_index = int(np.argmax(likelihood))
    base_index = int(np.argmin([abs(v - base) for v in values]))
    rng = np.random.default_rng(seed)
    boot_ours = np.empty((resamples, len(values), len(grids)))
    for c, grid in enumerate(grids):
        picks = rng.integers(0, grid.shape[1], size=(resamples, grid.shape[1]))
        boot_ours[:, :, c] = grid[:, picks].sum(axis=-1).T  # (resamples, values)
    boot_paper = rng.binomial(PAPER_SAMPLES, paper_passes / PAPER_SAMPLES, size=(resamples, len(grids)))
    boot = np.stack([_log_likelihood(boot_paper, PAPER_SAMPLES, boot_ours[:, v, :], n) for v in range(len(values))],
                    axis=1)  # (resamples, values)
    boot_best = np.asarray(values)[np.argmax(boot, axis=1)]
    gains = boot[:, best_index] - boot[:, base_index]
    return NetFit(parameter, values, names, values[base_index], [float(x) for x in likelihood], values[best_index],
                  (float(np.quantile(boot_best, 0.025)), float(np.quantile(boot_best, 0.975))),
                  {v: float(np.mean(boot_best == v)) for v in values},
                  float(likelihood[best_index] - likelihood[base_index]),
                  (float(np.quantile(gains, 0.025)), float(np.quantile(gains, 0.975))), float(np.mean(gains > 0)),
                  len(grids), resamples)


def held_out(cells: pd.DataFrame, variants_shown: list[str], hands=ARTICULATED) -> pd.DataFrame:
    """Per articulated hand and cage and per variant of ``variants_shown``: our passes of n, the
    paper's, the CMH p stratified by cell and the cells at or above the paper's rate."""
    from geocage.reporting.stats import pooled_tests

    rows = []
    for name in variants_shown:
        chosen = cells[(cells["variant"] == name) & cells["hand"].isin(hands)]
        pooled = pooled_tests(chosen)
        at_least = chosen.groupby(["hand", "cage"], sort=False)["at_least_paper"].sum()
        for r in pooled.itertuples(index=False):
            rows.append({"variant": name, "hand": r.hand, "cage": r.cage, "ours": r.ours, "n": r.n,
                         "paper": r.paper, "paper_n": r.paper_n, "p": r.p, "cells": r.cells,
                         "at_least_paper": int(at_least[(r.hand, r.cage)])})
    return pd.DataFrame(rows)


def largest_turn(quaternions: np.ndarray, settle_steps: int, steps_per_motion: int) -> float:
    """The largest angle (rad) the hand's reference frame turned within one motion, from its
    recorded orientations: ``quaternions`` (T, 4) xyzw over the states of a shake test's timeline
    (the first is the start), ``settle_steps`` still steps first, then motions of
    ``steps_per_motion`` steps. Per motion, the angle from the orientation at its start to each
    of its states; 0 without a motion."""
    from scipy.spatial.transform import Rotation

    quaternions = np.asarray(quaternions, dtype=np.float64)
    largest = 0.0
    for start in range(settle_steps, len(quaternions) - 1, steps_per_motion):
        states = quaternions[start:start + steps_per_motion + 1]
        turned = (Rotation.from_quat(states) * Rotation.from_quat(states[0]).inv()).magnitude()
        largest = max(largest, float(turned.max()))
    return largest
