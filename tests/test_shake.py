"""Stopping the shake test once the verdict is known gives the verdict of the full run.

A few hundred small tasks (a ball or a flat box in nets from closed to a tray, two
scales, random seeds) run with ``stop="decided"`` and ``stop="end"``; ``passed`` must
agree one by one, and the set must hold passes, falls decided by the floor and falls
decided by the hand's reach, so the comparison cannot be vacuous. The reach bound of
the articulated hands is checked in random joint configurations.
"""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
import trimesh
from conftest import assert_timelines_equal

from geocage.grasp.synthesis import load_hand_body
from geocage.hands.library import load_hand
from geocage.hands.spec import movable_joints
from geocage.sim import physics
from geocage.sim.hand import hand_reach
from geocage.sim.shake import verify_grasp

METRES_PER_UNIT = 0.155 / np.pi  # scale 1 with the Schunk finger length
FAST = dict(motions=3, steps_per_motion=100)  # 300 steps; a motion still turns by pi/3 in 80


def fibonacci_sphere(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    polar = np.arccos(1 - 2 * i / n)
    azimuth = np.pi * (1 + 5 ** 0.5) * i
    return np.column_stack([np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)])


def ball():
    mesh = trimesh.creation.icosphere(subdivisions=1, radius=0.5)
    return [(mesh.vertices, mesh.faces)]


def flat_box():
    mesh = trimesh.creation.box((1.0, 1.0, 0.3))
    return [(mesh.vertices, mesh.faces)]


def opened_net(rng: np.random.Generator, count: int = 120, sphere_radius: float = 0.12):
    """A closed net around the origin with a random cap cut away: from whole (holds) to a
    bowl or a tray (the object falls out, sooner or later)."""
    directions = fibonacci_sphere(count)
    keep = directions @ _unit(rng.normal(size=3)) < rng.uniform(-0.6, 1.01)
    centres = directions[keep] * (0.5 + sphere_radius + 0.05)
    if len(centres) == 0:
        centres = directions[:1] * (0.5 + sphere_radius + 0.05)
    return centres, np.full(len(centres), sphere_radius)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def tasks(count: int):
    """(parts, net, metres per unit, seed, floor depth): every fourth task has the floor
    close under the hand, so that it, not the hand's reach, decides some falls."""
    rng = np.random.default_rng(2024)
    for index in range(count):
        parts = ball() if index % 3 else flat_box()
        scale = (1.0, 4.0)[index % 2]
        floor_depth = 0.09 * scale if index % 4 == 3 else 2.0
        yield parts, opened_net(rng), scale * METRES_PER_UNIT, int(rng.integers(2 ** 31)), floor_depth


def test_stopping_when_decided_keeps_every_verdict():
    outcomes = []
    for parts, net, metres_per_unit, seed, floor_depth in tasks(200):
        decided = verify_grasp(parts, net, metres_per_unit, seed, stop="decided", floor_depth=floor_depth, **FAST)
        full = verify_grasp(parts, net, metres_per_unit, seed, stop="end", floor_depth=floor_depth, **FAST)
        assert decided["passed"] == full["passed"], (seed, decided["decided_by"])
        assert full["steps"] == full["scheduled_steps"] == 300 and full["decided_by"] == "end"
        if decided["decided_by"] == "end":  # nothing decided early: the very same run
            assert {k: v for k, v in decided.items() if k != "wall_time"} == \
                {k: v for k, v in full.items() if k != "wall_time"}
        else:
            assert not decided["passed"] and decided["steps"] < 300
            # the early stop is a prefix of the full run: it never sees a floor the full run did not
            assert decided["fell"] <= full["fell"]
        outcomes.append((decided["passed"], decided["decided_by"]))
    kinds = {kind for _, kind in outcomes}
    passes = sum(passed for passed, _ in outcomes)
    assert kinds == {"end", "floor", "reach"}, kinds
    assert 20 <= passes <= 180, passes  # a mix of holds and falls


def test_a_reused_world_replays_a_fresh_one():
    """physics.simulation() empties and reuses its worlds: a task run after others in a
    reused world gives exactly what it gives in a fresh one."""
    rng = np.random.default_rng(5)
    first, second = opened_net(rng), opened_net(rng)
    physics.close_idle_worlds()
    fresh = verify_grasp(ball(), first, METRES_PER_UNIT, 1, record=True, **FAST)
    verify_grasp(flat_box(), second, 4 * METRES_PER_UNIT, 2, friction=0.3, contact_breaking_threshold=0.05, **FAST)
    reused = verify_grasp(ball(), first, METRES_PER_UNIT, 1, record=True, **FAST)
    assert {k: v for k, v in fresh.items() if k not in ("wall_time", "timeline")} == \
        {k: v for k, v in reused.items() if k not in ("wall_time", "timeline")}
    assert_timelines_equal(fresh["timeline"], reused["timeline"])


def test_without_a_hand_only_the_floor_decides():
    decided = verify_grasp(ball(), None, METRES_PER_UNIT, 0)
    assert decided["decided_by"] == "floor" and decided["fell"] and not decided["passed"]
    # a free fall of 2 m from rest takes sqrt(2 * 2 / 9.81) s = 153 steps; it stops right there
    assert 140 <= decided["steps"] <= 170 and decided["scheduled_steps"] == 1000


def test_a_held_object_runs_to_the_end_either_way():
    net = (fibonacci_sphere(200) * 0.67, np.full(200, 0.12))  # closed
    decided = verify_grasp(ball(), net, METRES_PER_UNIT, 3, record=True, **FAST)
    assert decided["passed"] and decided["decided_by"] == "end" and decided["steps"] == 300
    assert len(decided["timeline"]["time"]) == 301


def test_stop_mode_is_checked():
    with pytest.raises(ValueError, match="stop"):
        verify_grasp(ball(), None, METRES_PER_UNIT, 0, stop="never")


@pytest.mark.parametrize("name", ["hexapus", "two_finger", "schunk_sdh", "anthropomorphic"])
def test_hand_reach_bounds_every_link_in_any_configuration(name):
    """Points of the hand's surface, found as the points nearest to far-away probes in
    many directions (support points), in random joint configurations, all lie within
    the reach bound, and some come near it."""
    spec = load_hand(name)
    rng = np.random.default_rng(7)
    directions = fibonacci_sphere(40)
    with physics.simulation() as client:
        body, indices = load_hand_body(client, spec, 0.155, position=np.zeros(3),
                                       orientation=np.array([0.0, 0.0, 0.0, 1.0]), fixed_base=True)
        probe = p.createMultiBody(0.0, p.createCollisionShape(p.GEOM_SPHERE, radius=0.001, physicsClientId=client),
                                  physicsClientId=client)
        joints = movable_joints(spec)
        limits = {j: p.getJointInfo(body, indices[j], physicsClientId=client)[8:10] for j in joints}
        reach = hand_reach(client, body, np.zeros(3))
        assert np.isfinite(reach) and reach > 0.155  # at least one finger length from the palm
        farthest = 0.0
        for _ in range(25):
            for joint in joints:
                low, high = limits[joint]
                p.resetJointState(body, indices[joint], rng.uniform(low, high), physicsClientId=client)
            for direction in directions:
                p.resetBasePositionAndOrientation(probe, (10.0 * direction).tolist(), [0, 0, 0, 1],
                                                  physicsClientId=client)
                points = p.getClosestPoints(body, probe, 20.0, physicsClientId=client)
                farthest = max([farthest] + [float(np.linalg.norm(point[5])) for point in points])
        assert farthest <= reach + 1e-9
        assert farthest > 0.6 * reach  # and the bound is not absurdly loose
