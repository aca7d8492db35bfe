"""The caging certificate (geocage.sim.escape) on cases whose answer is known."""

from __future__ import annotations

import time

import numpy as np
import pybullet as p
import pytest
import trimesh
from test_hands import dumbbell

from geocage.grasp.closed import articulated_hand_builder
from geocage.grasp.synthesis import synthesize_hand_grasp
from geocage.sim import physics
from geocage.sim.escape import certify_grasp, rotation_angle

MPU = 0.05  # metres per object unit
BUDGET = 10.0  # s: only a cap; the searches end after certify_grasp's default 10,000 state checks


def ball_parts(radius=1.0):
    ball = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    return [(np.asarray(ball.vertices), np.asarray(ball.faces))]


def shell(count: int, radius: float) -> np.ndarray:
    """Points spread evenly on a sphere (a Fibonacci lattice), (count, 3)."""
    i = np.arange(count) + 0.5
    polar, azimuth = np.arccos(1 - 2 * i / count), np.pi * (1 + 5 ** 0.5) * i
    return radius * np.c_[np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)]


def torus_parts(major=1.0, minor=0.3, segments=24, around=12):
    """A torus about z as ``segments`` convex pieces of its tube, scaled to bounding radius 1."""
    scale = 1.0 / (major + minor)
    theta = np.linspace(0, 2 * np.pi, around, endpoint=False)
    parts = []
    for k in range(segments):
        rings = []
        for phi in (2 * np.pi * k / segments, 2 * np.pi * (k + 1) / segments):
            radial = major + minor * np.cos(theta)
            rings.append(np.c_[radial * np.cos(phi), radial * np.sin(phi), minor * np.sin(theta)])
        hull = trimesh.convex.convex_hull(np.concatenate(rings) * scale)
        parts.append((np.asarray(hull.vertices), np.asarray(hull.faces)))
    return parts, major * scale, minor * scale


def ring(centre, normal, radius, count=48):
    """Points on a circle, (count, 3)."""
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    u = np.cross(normal, [1.0, 0, 0] if abs(normal[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    angle = np.linspace(0, 2 * np.pi, count, endpoint=False)
    return np.asarray(centre, float) + radius * (np.outer(np.cos(angle), u) + np.outer(np.sin(angle), v))


def assert_path_collision_free(parts, hand, result, penetration=0.001):
    """Check an escape path in a fresh world, on its own: densely (no point of the object
    moves more than a quarter of delta between checks), and that it ends out of reach."""
    path = result["path"]
    positions, quaternions = np.array(path["positions"]), np.array(path["quaternions"])
    assert len(positions) >= 2
    with physics.simulation(gravity=0.0) as client:
        obj = physics.create_convex_body(client, parts, metres_per_unit=MPU, density=1000.0, friction=1.0)
        start = np.array(p.getBasePositionAndOrientation(obj.body_id, physicsClientId=client)[0])
        assert np.allclose(positions[0], start)
        built = physics.sphere_net_hand(*hand, mass_ratio=10.0)(client, physics.HandContext(MPU, obj.mass, 1.0))
        for a, b, qa, qb in zip(positions[:-1], positions[1:], quaternions[:-1], quaternions[1:]):
            move = np.linalg.norm(b - a) + result["object_radius"] * rotation_angle(qa, qb)
            for t in np.linspace(0, 1, int(np.ceil(4 * move / result["delta"])) + 1):
                q = qa + t * (np.sign(np.dot(qa, qb)) * qb - qa)
                p.resetBasePositionAndOrientation(obj.body_id, a + t * (b - a), q / np.linalg.norm(q),
                                                  physicsClientId=client)
                points = p.getClosestPoints(obj.body_id, built.body_id, 0.0, physicsClientId=client)
                assert min((pt[8] for pt in points), default=0.0) >= -penetration - 1e-5, (t, a, b)
        end = np.linalg.norm(positions[-1] - np.asarray(built.reference_position))
        assert end > result["reach"] + result["object_radius"]


def sphere_cage(hole_deg: float | None):
    centres = shell(200, 1.5)
    if hole_deg is not None:  # the spheres within hole_deg of +z removed
        centres = centres[centres[:, 2] < 1.5 * np.cos(np.radians(hole_deg))]
    return centres, np.full(len(centres), 0.3)


def test_a_ball_in_a_closed_cage_of_spheres_finds_no_escape():
    # the sphere gaps (< 0.5 units wide) are narrower than the ball (diameter 2)
    result = certify_grasp(ball_parts(), sphere_cage(None), MPU, 1, time_limit=BUDGET)
    assert result["outcome"] == "no_escape_found" and result["path"] is None and result["lift"] is None
    assert result["start_clearance"] > 0 and result["checks"] > 1000


def test_the_same_cage_without_a_cap_wider_than_the_ball_lets_it_escape_upwards():
    hand = sphere_cage(80.0)  # opening radius 1.5 sin 80 - 0.3 = 1.18 > 1
    result = certify_grasp(ball_parts(), hand, MPU, 1, time_limit=BUDGET)
    assert result["outcome"] == "escaped"
    assert_path_collision_free(ball_parts(), hand, result)
    # the way out is up: the ball's centre must rise to the opening at least (0.26 units)
    assert result["lift"] >= 1.5 * np.cos(np.radians(80)) * MPU
    assert result["lift"] <= result["first_lift"] + 1e-12
    assert result["lift_fraction"] == pytest.approx(result["lift"] / (2 * MPU))
    again = certify_grasp(ball_parts(), hand, MPU, 1, time_limit=BUDGET)  # seeded: the same path
    assert again["path"] == result["path"] and again["lift"] == result["lift"]


def test_a_push_along_gravity_finds_the_way_down_through_a_hole_below_the_ball():
    centres = shell(200, 1.5)
    centres = centres[centres[:, 2] > -1.5 * np.cos(np.radians(80))]  # a hole of radius 1.48 - 0.3 below
    hand = (centres, np.full(len(centres), 0.3))
    result = certify_grasp(ball_parts(), hand, MPU, 5, time_limit=BUDGET)
    assert result["outcome"] == "escaped" and result["found_by"] == "rollout 0" and result["lift"] == 0.0
    assert_path_collision_free(ball_parts(), hand, result, penetration=0.001)
    planned = certify_grasp(ball_parts(), hand, MPU, 5, time_limit=BUDGET, rollout_steps=0)
    assert planned["found_by"] in ("planner", None) and planned["rollout_steps"] == 0


def test_a_ring_round_a_torus_tube_cages_it_and_a_ring_larger_than_the_torus_does_not():
    parts, major, minor = torus_parts()
    linked = ring([major, 0, 0], [0, 1, 0], minor + 0.12)  # round the tube, in the xz-plane
    hand = (linked, np.full(len(linked), 0.04))
    result = certify_grasp(parts, hand, MPU, 2, time_limit=BUDGET)
    assert result["outcome"] == "no_escape_found" and result["start_clearance"] > 0

    around = ring([0, 0, 0], [0, 0, 1], 1.15)  # coaxial and wider than the torus: it slides out along z
    hand = (around, np.full(len(around), 0.04))
    result = certify_grasp(parts, hand, MPU, 2, time_limit=BUDGET)
    assert result["outcome"] == "escaped"
    assert_path_collision_free(parts, hand, result)


def test_an_open_hand_beside_an_object_lets_it_go_at_once():
    hand = (ring([0, 2.5, 0], [0, 0, 1], 0.5, count=8), np.full(8, 0.2))  # spheres beside the ball
    began = time.perf_counter()
    result = certify_grasp(ball_parts(), hand, MPU, 3, time_limit=BUDGET)
    assert result["outcome"] == "escaped" and result["search_time"] < 0.2
    assert time.perf_counter() - began < 1.0
    assert result["lift"] == pytest.approx(0.0, abs=0.02)  # it can leave sideways, without rising


def test_two_fingers_closed_round_the_dumbbells_bar_cage_it_and_opened_let_it_go():
    """The shake test's friction-0 control (tests/test_hands.py) seen geometrically."""
    parts = dumbbell()
    metres_per_unit = 4 * 0.155 / np.pi
    grasp = synthesize_hand_grasp(parts, "two_finger", np.array([0, 0, 0.12 / 1.05]), np.array([0, 0, 1.0]),
                                  np.array([1.0, 0, 0]), "S1", metres_per_unit, line_centre=np.zeros(3),
                                  finger_collisions=True)
    assert grasp["all_fingers_closed"]
    result = certify_grasp(parts, articulated_hand_builder(grasp), metres_per_unit, 4, time_limit=BUDGET)
    assert result["outcome"] == "no_escape_found", result
    opened = dict(grasp, joint_angles=[grasp["preshape"][name] for name in grasp["joint_names"]])
    result = certify_grasp(parts, articulated_hand_builder(opened), metres_per_unit, 4, time_limit=BUDGET)
    assert result["outcome"] == "escaped" and result["lift"] < 1e-9  # it slides out sideways


def test_an_open_articulated_hand_beside_the_object_lets_it_go_in_a_fifth_of_a_second():
    parts = dumbbell()
    metres_per_unit = 4 * 0.155 / np.pi
    grasp = synthesize_hand_grasp(parts, "hexapus", np.array([0, 0, 0.12 / 1.05]), np.array([0, 0, 1.0]),
                                  np.array([1.0, 0, 0]), "S2", metres_per_unit, line_centre=np.zeros(3))
    beside = dict(grasp, joint_angles=[grasp["preshape"][name] for name in grasp["joint_names"]],
                  base_position=(np.array(grasp["base_position"]) + [0, 2.5 * metres_per_unit, 0]).tolist())
    result = certify_grasp(parts, articulated_hand_builder(beside), metres_per_unit, 6, time_limit=BUDGET)
    assert result["outcome"] == "escaped" and result["search_time"] < 0.2, result["search_time"]
    assert result["start_clearance"] > 0.5 * metres_per_unit  # nowhere near it


def test_bad_options_are_named():
    with pytest.raises(ValueError, match="certify.planner"):
        certify_grasp(ball_parts(), sphere_cage(None), MPU, 1, planner="Dijkstra")
    with pytest.raises(ValueError, match="time_limit"):
        certify_grasp(ball_parts(), sphere_cage(None), MPU, 1, time_limit=0)
