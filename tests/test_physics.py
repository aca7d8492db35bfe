"""Physics core: convex decomposition, net of points, and the caging test.

The verifier is proven by controls whose outcome is known: no hand (falls), a ball
inside a closed net (held), a flat box on a net on one side only (slides off), and
exact replay of a task.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import assert_timelines_equal

from geocage.grasp.net import net_of_points
from geocage.mesh.decompose import decompose_mesh, decomposition_stats
from geocage.mesh.surface import SurfaceQuery, closest_point_on_triangles
from geocage.sim import physics
from geocage.sim.shake import rotation_schedule, verify_grasp

# Scale 1 with the Schunk finger length: bounding radius F_l / pi ~ 4.9 cm.
METRES_PER_UNIT = 0.155 / np.pi
SEEDS = (0, 1, 2)


# ------------------------------------------------------------------ small objects


def manifold_mesh(solid) -> tuple[np.ndarray, np.ndarray]:
    mesh = solid.to_mesh()
    return (np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3],
            np.asarray(mesh.tri_verts, dtype=np.int64))


def l_shape() -> tuple[np.ndarray, np.ndarray]:
    """Two 0.3-thick bars of length 1 meeting at the origin corner (volume 0.153)."""
    import manifold3d as mf

    return manifold_mesh(mf.Manifold.cube([1.0, 0.3, 0.3]) + mf.Manifold.cube([0.3, 1.0, 0.3]))


def box_signed_distance(points: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Exact signed distance to an axis-aligned box (negative inside)."""
    centre, half = (low + high) / 2, (high - low) / 2
    q = np.abs(points - centre) - half
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)


def fibonacci_sphere(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    polar = np.arccos(1 - 2 * i / n)
    azimuth = np.pi * (1 + 5 ** 0.5) * i
    return np.column_stack([np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar),
                            np.cos(polar)])


def ball_parts(radius: float = 0.5):
    ball = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    return [(ball.vertices, ball.faces)]


def closed_net(ball_radius=0.5, count=200, sphere_radius=0.1, gap=0.05):
    """Spheres all around the ball; neighbours overlap, so no hole lets it out."""
    centres = fibonacci_sphere(count) * (ball_radius + sphere_radius + gap)
    spacing = np.sqrt(4 * np.pi * (ball_radius + sphere_radius + gap) ** 2 / count)
    assert 2 * sphere_radius > spacing  # the net is closed
    return centres, np.full(count, sphere_radius)


def result_without_time(result: dict) -> dict:
    return {key: value for key, value in result.items() if key not in ("wall_time", "timeline")}


# ------------------------------------------------------------------- decomposition


def test_decompose_l_shape_parts_cover_the_volume_deterministically():
    vertices, faces = l_shape()
    parts = decompose_mesh(vertices, faces, seed=0)
    again = decompose_mesh(vertices, faces, seed=0)
    assert len(parts) >= 2
    assert len(parts) == len(again)
    for (v1, f1), (v2, f2) in zip(parts, again):
        assert np.array_equal(v1, v2) and np.array_equal(f1, f2)
    for v, f in parts:  # every part is convex: its vertices are its hull's
        hull = trimesh.convex.convex_hull(v)
        assert abs(hull.volume - trimesh.Trimesh(v, f).volume) < 1e-9
    stats = decomposition_stats(parts, vertices, faces)
    assert stats["part_count"] == len(parts)
    assert abs(stats["mesh_volume"] - 0.153) < 1e-6  # manifold3d stores float32
    assert 0.99 < stats["hull_volume_ratio"] < 1.03
    assert stats["max_excess"] < 0.02
    assert stats["uncovered_fraction"] == 0.0


def test_decompose_small_dumbbell_splits_balls_from_bar():
    import manifold3d as mf

    ball = mf.Manifold.sphere(0.3, 24)
    bar = mf.Manifold.cylinder(1.0, 0.1, 0.1, 16, True).rotate([0.0, 90.0, 0.0])
    vertices, faces = manifold_mesh(ball.translate([-0.5, 0, 0]) + ball.translate([0.5, 0, 0]) + bar)
    parts = decompose_mesh(vertices, faces)
    assert len(parts) >= 3
    assert 0.99 < decomposition_stats(parts, vertices, faces)["hull_volume_ratio"] < 1.05


def test_decompose_checks_its_input():
    vertices, faces = l_shape()
    with pytest.raises(ValueError, match="faces must be"):
        decompose_mesh(vertices, faces.astype(float))
    with pytest.raises(ValueError, match="vertices must be"):
        decompose_mesh(vertices[:, :2], faces)
    with pytest.raises(ValueError, match="preprocess_mode"):
        decompose_mesh(vertices, faces, preprocess_mode="maybe")


# ---------------------------------------------------------------- net of points


def test_closest_point_on_triangles_beats_dense_sampling():
    rng = np.random.default_rng(3)
    a, b, c, points = (rng.normal(size=(300, 3)) for _ in range(4))
    closest, bary = closest_point_on_triangles(points, a, b, c)
    assert bary.min() >= 0 and np.abs(bary.sum(axis=1) - 1).max() < 1e-12
    grid = np.linspace(0, 1, 201)
    u, v = np.meshgrid(grid, grid)
    keep = u + v <= 1
    u, v = u[keep], v[keep]
    samples = (u[None, :, None] * a[:, None] + v[None, :, None] * b[:, None]
               + (1 - u - v)[None, :, None] * c[:, None])
    brute = np.linalg.norm(samples - points[:, None], axis=2).min(axis=1)
    exact = np.linalg.norm(closest - points, axis=1)
    assert (exact - brute).max() <= 1e-12
    assert (brute - exact).max() < 0.02  # grid spacing 1/200 of a unit-size triangle


def test_net_of_points_on_sphere_keeps_the_requested_clearance():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    rng = np.random.default_rng(0)
    cap = sphere.vertices[sphere.vertices[:, 2] > 0.3]
    noisy = cap + rng.uniform(-0.01, 0.01, cap.shape)  # points from a "noisy" mesh
    centres, radii, index = net_of_points(sphere.vertices, sphere.faces, noisy, sphere_radius=0.03,
                                          offset=0.2, clearance=0.02, return_index=True)
    assert len(centres) == len(noisy) and np.array_equal(index, np.arange(len(noisy)))
    gaps = SurfaceQuery(sphere.vertices, sphere.faces).signed_distance(centres) - radii
    assert gaps.min() >= 0.02 - 1e-9
    assert gaps.max() <= 0.02 + 2 * 0.2 / 50 / 2 ** 12  # the last bisection interval
    # and against the true sphere the mesh approximates (facets sit inside it)
    analytic = np.linalg.norm(centres, axis=1) - radii - 1.0
    assert np.all((analytic > 0.019) & (analytic < 0.0201))
    # spheres stay over their points: along the outward radial direction
    directions = centres / np.linalg.norm(centres, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", directions, noisy / np.linalg.norm(noisy, axis=1, keepdims=True)).min() > 0.999


def test_net_of_points_on_box_is_outside_with_clearance():
    box = trimesh.creation.box((1.0, 2.0, 0.5))
    points = trimesh.sample.sample_surface(box, 400, seed=0)[0]
    centres, radii = net_of_points(box.vertices, box.faces, points, sphere_radius=0.05,
                                   offset=0.3, clearance=0.01)
    assert len(centres) == len(points)
    gaps = box_signed_distance(centres, np.array([-0.5, -1, -0.25]), np.array([0.5, 1, 0.25])) - radii
    assert gaps.min() >= 0.01 - 1e-9 and gaps.max() <= 0.01 + 1e-5


def test_net_of_points_in_a_concave_corner_never_touches_the_object():
    vertices, faces = l_shape()
    # points on the inner faces near the re-entrant edge x = y = 0.3
    t = np.linspace(0.31, 0.6, 8)
    points = np.concatenate([np.column_stack([t, np.full_like(t, 0.3), np.full_like(t, 0.15)]),
                             np.column_stack([np.full_like(t, 0.3), t, np.full_like(t, 0.15)])])
    centres, radii, index = net_of_points(vertices, faces, points, sphere_radius=0.05, offset=0.1,
                                          clearance=0.02, return_index=True)
    union = np.minimum(box_signed_distance(centres, np.zeros(3), np.array([1.0, 0.3, 0.3])),
                       box_signed_distance(centres, np.zeros(3), np.array([0.3, 1.0, 0.3])))
    assert len(index) > 0
    assert (union - radii).min() >= 0.02 - 1e-9


def brute_distance_to_triangles(points, vertices, faces):
    """Exact unsigned distance from points to a triangle soup, by brute force."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    best = np.full(len(points), np.inf)
    for index, point in enumerate(points):
        repeated = np.repeat(point[None], len(faces), axis=0)
        closest, _ = closest_point_on_triangles(repeated, a, b, c)
        best[index] = np.linalg.norm(closest - repeated, axis=1).min()
    return best


def test_net_of_points_keeps_clear_of_parts_that_bridge_a_concavity():
    vertices, faces = l_shape()
    bridge = trimesh.convex.convex_hull(vertices)  # one part over the whole L
    t = np.linspace(0.4, 0.9, 6)
    points = np.column_stack([t, np.full_like(t, 0.3), np.full_like(t, 0.15)])  # inner face
    plain, radii = net_of_points(vertices, faces, points, sphere_radius=0.05, offset=0.6,
                                 clearance=0.02)
    centres, radii, index = net_of_points(vertices, faces, points, sphere_radius=0.05, offset=0.6,
                                          clearance=0.02, parts=[(bridge.vertices, bridge.faces)],
                                          return_index=True)
    assert np.array_equal(index, np.arange(len(points)))
    # measured against the mesh only, the spheres sit inside the bridging part
    plane_gap = (plain @ bridge.face_normals.T - np.einsum("ij,ij->i", bridge.face_normals,
                                                              bridge.triangles[:, 0])).max(axis=1)
    assert plane_gap.max() < 0
    # measured against both, they clear the part (exact distance, brute force) ...
    gaps = brute_distance_to_triangles(centres, bridge.vertices, bridge.faces) - radii
    assert gaps.min() >= 0.02 - 1e-9 and gaps.max() < 0.02 + 1e-4
    # ... and lie outside it
    plane_gap = (centres @ bridge.face_normals.T - np.einsum("ij,ij->i", bridge.face_normals,
                                                                bridge.triangles[:, 0])).max(axis=1)
    assert plane_gap.min() > 0


def test_inset_hull_moves_faces_in_and_spares_thin_parts():
    box = trimesh.creation.box((0.1, 0.2, 0.3))
    inset = trimesh.convex.convex_hull(physics.inset_hull(box.vertices, 0.001))
    assert np.abs(inset.bounds - np.array([[-0.049, -0.099, -0.149], [0.049, 0.099, 0.149]])).max() < 1e-12
    sheet = trimesh.creation.box((0.1, 0.1, 0.001))
    thin = trimesh.convex.convex_hull(physics.inset_hull(sheet.vertices, 0.001))
    assert abs(thin.extents[2] - 0.001 * (1 - 0.45)) < 1e-12  # each face in by 0.45 of the half-thickness


def test_net_of_points_checks_its_input():
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="clearance"):
        net_of_points(box.vertices, box.faces, box.vertices, sphere_radius=0.1, offset=0.1,
                      clearance=0.2)
    with pytest.raises(ValueError, match=r"points must be \(n, 3\)"):
        net_of_points(box.vertices, box.faces, box.vertices[:, :2], sphere_radius=0.1, offset=0.2,
                      clearance=0.1)


# ------------------------------------------------------------------------ physics


def test_mass_properties_of_two_boxes():
    low = trimesh.creation.box((1.0, 1.0, 1.0))
    high = trimesh.creation.box((1.0, 1.0, 1.0))
    high.apply_translation([0.0, 0.0, 2.0])
    props = physics.convex_parts_mass_properties(
        [(low.vertices, low.faces), (high.vertices, high.faces)], density=3.0)
    assert abs(props.mass - 6.0) < 1e-12
    assert np.abs(props.center_of_mass - [0, 0, 1]).max() < 1e-12
    # each cube m/6 about its centre, plus m d^2 for d = 1 along z
    expected = np.diag([2 * (0.5 + 3.0), 2 * (0.5 + 3.0), 2 * 0.5])
    assert np.abs(props.inertia - expected).max() < 1e-9


def test_rotation_schedule_turns_by_angle_about_random_axes():
    orientations, axes = rotation_schedule(5, motions=4, steps_per_motion=100, angle=np.pi / 3,
                                           angular_speed=np.pi, time_step=1 / 240)
    again, _ = rotation_schedule(5, motions=4, steps_per_motion=100, angle=np.pi / 3,
                                 angular_speed=np.pi, time_step=1 / 240)
    assert orientations.shape == (400, 4) and np.array_equal(orientations, again)
    assert np.abs(np.linalg.norm(axes, axis=1) - 1).max() < 1e-12
    from scipy.spatial.transform import Rotation

    ends = Rotation.from_quat(orientations[99::100])
    starts = [Rotation.identity()] + [ends[k] for k in range(3)]
    for k in range(4):
        turn = ends[k] * starts[k].inv()
        assert abs(turn.magnitude() - np.pi / 3) < 1e-9
        assert np.abs(turn.as_rotvec() / np.pi * 3 - axes[k]).max() < 1e-9
    with pytest.raises(ValueError, match="lasts"):
        rotation_schedule(0, angle=np.pi, angular_speed=1.0)


@pytest.mark.parametrize("seed", SEEDS)
def test_without_a_hand_the_object_falls(seed):
    result = verify_grasp(ball_parts(), None, METRES_PER_UNIT, seed, stop="end")  # every step
    assert result["fell"] and not result["passed"]
    assert result["contact_steps"] == 0 and result["steps"] == 1000 and result["decided_by"] == "end"
    assert result["object_pose"]["position"][2] < -1.9  # on the floor 2 m below


@pytest.mark.parametrize("seed", SEEDS)
def test_a_closed_net_holds_the_ball(seed):
    result = verify_grasp(ball_parts(), closed_net(), METRES_PER_UNIT, seed)
    assert result["passed"] and not result["fell"]
    assert result["final_distance"] <= 0.015
    # the ball can only rattle inside: at most the gap in the net (0.05 units each side)
    assert result["displacement"] < 0.1 * METRES_PER_UNIT
    assert result["contact_steps"] > 500
    assert result["initial_distance"] > 0  # the net starts clear of the ball


@pytest.mark.parametrize("seed", SEEDS)
def test_a_net_on_one_side_of_a_flat_box_cannot_hold_it(seed):
    box = trimesh.creation.box((1.6, 1.6, 0.2))
    grid = np.linspace(-0.7, 0.7, 15)
    x, y = np.meshgrid(grid, grid)
    underside = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, -0.1)])
    net = net_of_points(box.vertices, box.faces, underside, sphere_radius=0.05, offset=0.2,
                        clearance=0.03)
    # the box rests on the net (a tray) until the rotations tip it off
    result = verify_grasp([(box.vertices, box.faces)], net, METRES_PER_UNIT, seed)
    assert result["contact_steps"] > 50
    # the run stops once the box is out of the net's reach for good ...
    assert not result["passed"] and result["decided_by"] == "reach" and result["steps"] < 1000
    # ... and run to the end, the box lands on the floor
    full = verify_grasp([(box.vertices, box.faces)], net, METRES_PER_UNIT, seed, stop="end")
    assert full["fell"] and not full["passed"]


def test_the_same_task_replays_exactly():
    net = closed_net(count=150, sphere_radius=0.12)
    first = verify_grasp(ball_parts(), net, METRES_PER_UNIT, 11, record=True)
    second = verify_grasp(ball_parts(), net, METRES_PER_UNIT, 11, record=True)
    assert result_without_time(first) == result_without_time(second)
    assert_timelines_equal(first["timeline"], second["timeline"])  # the hand samples too
    assert first["timeline"]["object_position"].shape == (1001, 3)
    assert first["timeline"]["distance"].shape == (1001,) and first["timeline"]["hand_samples"] is None  # a net
    other = verify_grasp(ball_parts(), net, METRES_PER_UNIT, 12)
    assert other["hand_pose"]["quaternion"] != first["hand_pose"]["quaternion"]


def test_result_is_json_serialisable_and_timeline_starts_at_the_start():
    import json

    result = verify_grasp(ball_parts(), closed_net(), METRES_PER_UNIT, 0, record=True,
                          motions=2)
    timeline = result.pop("timeline")
    json.dumps(result, allow_nan=False)
    assert result["steps"] == 200 and len(timeline["time"]) == 201
    assert np.abs(timeline["object_position"][0]).max() < 1e-12  # object frame starts at 0
    assert np.abs(timeline["hand_position"][0] - result["hand_initial_pose"]["position"]).max() < 1e-12


def test_verify_checks_its_input():
    with pytest.raises(ValueError, match="floor_depth"):
        verify_grasp(ball_parts(), closed_net(), METRES_PER_UNIT, 0, floor_depth=0.01)
    with pytest.raises(ValueError, match="metres_per_unit"):
        verify_grasp(ball_parts(), closed_net(), 0.0, 0)


def test_a_hand_builder_plugs_in_like_a_net():
    centres, radii = closed_net()
    calls = []

    def builder(client, context):
        calls.append(context)
        return physics.sphere_net_hand(centres, radii)(client, context)

    built = verify_grasp(ball_parts(), builder, METRES_PER_UNIT, 4, motions=2)
    plain = verify_grasp(ball_parts(), (centres, radii), METRES_PER_UNIT, 4, motions=2)
    assert result_without_time(built) == result_without_time(plain)
    assert len(calls) == 1 and calls[0].metres_per_unit == METRES_PER_UNIT
    assert abs(calls[0].object_mass - plain["object_mass"]) < 1e-15 and calls[0].friction == 1.0
