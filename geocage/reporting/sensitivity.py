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
    hand's hold being a tenth of a millimetre at most (``benchmarks/bench_verify.py``): it
    fails at every threshold up to ``2 * recorded_threshold`` (exactly, up to that tenth of
    a millimetre at the top). Beyond that the verdict cannot be derived: ValueError.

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
