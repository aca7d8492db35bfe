"""The shake test's parameters: the sweep's variants, the rotation reaching the simulation,
verdicts at other success distances derived exactly, the fit on the net, and the range checks."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from test_shake import METRES_PER_UNIT, ball, fibonacci_sphere, flat_box, opened_net

from geocage.reporting import sensitivity as sens
from geocage.sim.shake import verify_grasp
from geocage.workflow.params import PROJECT_ROOT, ParamsError, load_params

FAST = dict(motions=3, steps_per_motion=100)
PARAMS = PROJECT_ROOT / "params.yaml"


def _same(a: dict, b: dict) -> bool:
    drop = ("wall_time", "timeline", "scheduled_steps")
    return {k: v for k, v in a.items() if k not in drop} == {k: v for k, v in b.items() if k not in drop}


def test_a_rotation_of_zero_is_the_hand_held_at_rest():
    """angle = 0 gives exactly the run of a hand held still as long, so it holds every grasp the
    simulation holds at rest; an object it holds comes to rest in the hand once the contacts
    have settled (the first motion's 100 steps) and creeps less than 0.5 mm (1 % of its radius) after that."""
    rng = np.random.default_rng(11)
    held_at_rest = tipped = 0
    for index in range(24):
        net = opened_net(rng)
        still = verify_grasp(ball(), net, METRES_PER_UNIT, index, angle=0.0, record=True, **FAST)
        rest = verify_grasp(ball(), net, METRES_PER_UNIT, index, motions=0, settle_steps=300)
        assert _same(still, rest), index
        if still["passed"]:
            held_at_rest += 1
            timeline = still["timeline"]
            relative = timeline["object_position"] - timeline["hand_position"]
            assert np.linalg.norm(relative[-1] - relative[100]) < 0.01 * METRES_PER_UNIT, index
            tipped += not verify_grasp(ball(), net, METRES_PER_UNIT, index, angle=math.pi / 3, **FAST)["passed"]
    assert held_at_rest >= 6 and tipped >= 2, (held_at_rest, tipped)  # trays that hold at rest and tip when turned


def test_a_larger_rotation_never_records_a_smaller_turn():
    net = (fibonacci_sphere(200) * 0.67, np.full(200, 0.12))  # closed: the hand turns with the ball inside
    recorded = []
    degrees = (0, 15, 30, 45, 60, 90)
    for value in degrees:
        angle = math.radians(value)
        steps = max(100, math.ceil(angle / math.pi * 240 - 1e-9))
        run = verify_grasp(ball(), net, METRES_PER_UNIT, 7, angle=angle, motions=3, steps_per_motion=steps,
                           record=True)
        recorded.append(sens.largest_turn(run["timeline"]["hand_quaternion"], 0, steps))
    assert all(b >= a for a, b in zip(recorded, recorded[1:])), recorded
    # the held hand follows its target a few steps late: a turn with no hold after it (90 deg in
    # 120 steps) ends about 2 deg short when the next motion begins
    assert np.allclose(np.degrees(recorded), degrees, atol=3.0), np.degrees(recorded)


def test_verdicts_at_other_distances_are_those_simulated():
    rng = np.random.default_rng(3)
    rows = {0.005: [], 0.015: [], 0.03: []}
    for index in range(40):
        parts = ball() if index % 3 else flat_box()
        scale = (1.0, 4.0)[index % 2]
        net = opened_net(rng)
        for threshold in rows:
            rows[threshold].append(verify_grasp(parts, net, scale * METRES_PER_UNIT, index,
                                                distance_threshold=threshold, **FAST))
    recorded = pd.DataFrame(rows[0.015])
    assert {"end", "reach"} <= set(recorded["decided_by"])
    for threshold in (0.005, 0.03):
        derived = sens.verdict_at_distance(recorded["fell"], recorded["final_distance"].astype(float),
                                           recorded["decided_by"], threshold, 0.015)
        assert derived.tolist() == [r["passed"] for r in rows[threshold]], threshold
    with pytest.raises(ValueError, match="twice"):
        sens.verdict_at_distance(recorded["fell"], recorded["final_distance"], recorded["decided_by"], 0.031, 0.015)


def test_verdict_at_distance_reads_each_way_a_run_ends():
    fell = np.array([False, False, True, False, False])
    distance = np.array([0.001, 0.012, 0.0, 0.04, np.nan])
    decided = np.array(["end", "end", "floor", "reach", "end"], dtype=object)
    at_5mm = sens.verdict_at_distance(fell, distance, decided, 0.005, 0.015)
    assert at_5mm.tolist() == [True, False, False, False, False]
    assert sens.verdict_at_distance(fell, distance, decided, 0.03, 0.015).tolist() == [True, True, False, False, False]


def test_the_sweep_varies_one_parameter_at_a_time_and_gives_a_turn_its_steps():
    params, _ = load_params(PARAMS)
    variants = {v.name: v for v in sens.variants(params.verify.model_dump())}
    assert variants["base"].overrides == ()
    assert variants["angle_90"].overrides[1] == "verify.steps_per_motion=120"  # 90 deg at pi rad/s: 0.5 s
    assert variants["speed_0.5pi"].overrides[1] == "verify.steps_per_motion=160"
    assert len(variants["angle_30"].overrides) == 1 and "angle_60" not in variants
    assert variants["distance_5mm"].derived_from == "base"
    for variant in variants.values():  # every simulated variant is a valid params file
        load_params(PARAMS, list(variant.overrides))


@pytest.mark.parametrize("override, key", [
    ("verify.angle=-0.1", "verify.angle"), ("verify.angle=3.5", "verify.angle"),
    ("verify.angular_speed=0", "verify.angular_speed"), ("verify.distance_threshold=0", "verify.distance_threshold"),
    ("verify.angle=1.5707963267948966", "verify.steps_per_motion"), ("verify.floor_depth=0.01", "verify.floor_depth"),
])
def test_shake_parameters_out_of_range_are_refused_with_the_key(override, key):
    with pytest.raises(ParamsError, match=key.replace(".", r"\.")):
        load_params(PARAMS, [override])


def _fit_rows(rates: dict[str, list[float]], paper_rates: list[float], samples: int = 10):
    """Verdicts of the net in len(paper_rates) cells with ``rates[variant][cell]`` of passes."""
    rows = []
    for name, per_cell in rates.items():
        for cell, rate in enumerate(per_cell):
            passes = int(round(rate * samples))
            for sample in range(samples):
                rows.append({"variant": name, "object": f"o{cell}", "scale": 1.0, "sample": sample + 1,
                             "hand": "net", "cage": "S2", "passed": sample < passes})
    paper = pd.DataFrame({"object": [f"o{c}" for c in range(len(paper_rates))], "scale": 1.0, "net_S2": paper_rates})
    return pd.DataFrame(rows), paper


def test_the_net_fit_finds_the_value_that_reproduces_the_paper():
    paper_rates = [0.0, 0.2, 0.5, 0.8, 1.0, 0.3, 0.6, 0.9] * 3
    rates = {"low": [min(1.0, r + 0.5) for r in paper_rates], "base": [max(0.0, r - 0.5) for r in paper_rates],
             "good": paper_rates, "high": [1.0 - r for r in paper_rates]}
    verdicts, paper = _fit_rows(rates, paper_rates)
    axis = [(15.0, "low"), (30.0, "good"), (60.0, "base"), (90.0, "high")]
    fit = sens.net_fit(verdicts, paper, axis, 60.0, "angle", resamples=400)
    assert fit.best == 30.0 and fit.interval == (30.0, 30.0) and fit.clearly_better
    assert fit.gain > 0 and fit.gain_interval[0] > 0 and fit.gain_positive == 1.0


def test_the_net_fit_keeps_the_base_when_the_values_are_alike():
    paper_rates = [0.0, 0.2, 0.5, 0.8, 1.0, 0.3, 0.6, 0.9] * 3
    nudged = [min(1.0, r + 0.1) if i % 2 else r for i, r in enumerate(paper_rates)]
    verdicts, paper = _fit_rows({"base": paper_rates, "other": nudged}, paper_rates)
    fit = sens.net_fit(verdicts, paper, [(30.0, "other"), (60.0, "base")], 60.0, "angle", resamples=400)
    assert fit.best == 60.0 and not fit.clearly_better


SWEEP = PROJECT_ROOT / "reports" / "shake_sensitivity"


def test_the_committed_sweep_report_is_what_its_csv_gives():
    from geocage.reporting import sensitivity_report

    data = sensitivity_report.load(SWEEP)
    committed = (SWEEP.parent / "shake_sensitivity.md").read_text()
    assert sensitivity_report.render(data) == committed
    grasps = int((data.verdicts["variant"] == "base").sum())
    assert f"{grasps} grasps per variant" in committed
    # one net verdict of the sweep flipped: the report no longer matches
    row = data.verdicts.index[(data.verdicts["variant"] == "angle_30") & (data.verdicts["hand"] == "net")][0]
    data.verdicts.loc[row, "passed"] = not data.verdicts.loc[row, "passed"]
    data.success = sens.success_table(data.verdicts)
    data.cells = sens.cell_status(data.verdicts, data.paper)
    assert sensitivity_report.render(data) != committed


def test_the_readme_quotes_the_sweep_as_its_report_says():
    import re

    readme = (PROJECT_ROOT / "README.md").read_text()
    start = readme.index("**What a verdict depends on.**")
    paragraph = readme[start:readme.index("\n\n", start)]
    report = (SWEEP.parent / "shake_sensitivity.md").read_text()
    figures = re.findall(r"\d+(?:\.\d+)? (?:%|min)|\d+°", paragraph)
    assert len(figures) >= 8, figures
    missing = [f for f in figures if f not in report and f not in ("45 min",)]  # the target, not a measurement
    assert not missing, f"README figures not in reports/shake_sensitivity.md: {missing}"
