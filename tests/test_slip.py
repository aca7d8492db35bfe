"""geocage.scores.slip: the compiled slip margin of one side equals the brute-force definition bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from geocage.scores import slip


def _ring(rng, sides: int, centre=(0.0, 0.0), wobble: float = 0.3) -> np.ndarray:
    """A closed, star-shaped polygon (sides + 1, 2) round ``centre``, radius 1 +- wobble; one
    corner in each of ``sides`` equal sectors, so that no gap reaches pi and it winds round
    ``centre`` (sides >= 5)."""
    angle = 2.0 * np.pi * (np.arange(sides) + rng.uniform(0.0, 1.0, sides)) / sides
    radius = 1.0 + rng.uniform(-wobble, wobble, sides)
    polygon = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)]) + np.asarray(centre)
    return np.vstack([polygon, polygon[:1]])


def _side(rng, k: int):
    """k vertices round Z: (x, y) within radius 2, heights in [-1, 1]; x, y, h, rho."""
    x, y = rng.uniform(-2.0, 2.0, (2, k))
    h = rng.uniform(-1.0, 1.0, k)
    return x, y, h, np.sqrt(x * x + y * y)


def _to_ring(polygon: np.ndarray) -> float:
    a, b = polygon[:-1], polygon[1:]
    ab = b - a
    t = np.clip(-(a * ab).sum(axis=1) / (ab ** 2).sum(axis=1), 0.0, 1.0)
    return float(np.linalg.norm(a + t[:, None] * ab, axis=1).min())


@pytest.mark.parametrize("seed", range(40))
def test_side_margin_equals_the_brute_force_definition(seed):
    rng = np.random.default_rng(seed)
    winds = seed % 4 != 3  # every fourth polygon lies beside Z, not round it
    polygon = _ring(rng, int(rng.integers(5, 40)), centre=(0.0, 0.0) if winds else (2.5, 0.5))
    x, y, h, rho = _side(rng, int(rng.integers(1, 300)))
    slants = slip.slide_slants(float(rng.choice([0.0, 30.0, 60.0])))
    exact = slip.outside_distances(x, y, h, polygon, slants).min()
    assert slip.side_margin(x, y, h, rho, polygon, _to_ring(polygon), slants, winds=winds) == exact
    # with a value to beat: min(value, margin), exactly
    for value in (exact / 2, exact, 2 * exact + 0.1):
        assert slip.side_margin(x, y, h, rho, polygon, _to_ring(polygon), slants, value=value,
                                winds=winds) == min(value, exact)
    # with a floor: below it as soon as known, else the exact margin
    for floor in (exact / 2, exact * 1.5 + 0.01):
        got = slip.side_margin(x, y, h, rho, polygon, _to_ring(polygon), slants, floor=floor, winds=winds)
        assert got == exact if exact >= floor else exact <= got < floor


def test_a_side_inside_its_ring_has_margin_zero_and_an_empty_side_keeps_the_value():
    rng = np.random.default_rng(1)
    polygon = _ring(rng, 24, wobble=0.05)
    x, y = rng.uniform(-0.5, 0.5, (2, 50))
    h = np.zeros(50)
    assert slip.side_margin(x, y, h, np.hypot(x, y), polygon, _to_ring(polygon), slip.slide_slants(0.0)) == 0.0
    empty = np.zeros(0)
    assert slip.side_margin(empty, empty, empty, empty, polygon, 0.9, slip.slide_slants(60.0), value=0.25) == 0.25


def test_the_radius_shortcut_is_not_used_for_a_ring_beside_z():
    """Beside Z, a point far from Z can lie close to the polygon and one near Z far from it:
    |p| - to_ring bounds nothing, and the margin must still be the largest outside distance."""
    polygon = _ring(np.random.default_rng(2), 16, centre=(3.0, 0.0), wobble=0.0)  # unit circle round (3, 0)
    to_ring = _to_ring(polygon)                                                  # 2
    x, y, h = np.array([0.0, 4.5]), np.array([0.0, 0.0]), np.zeros(2)   # 2 and 0.5 outside the ring
    rho = np.abs(x)
    slants = slip.slide_slants(0.0)
    exact = slip.outside_distances(x, y, h, polygon, slants).min()
    assert exact > 1.9
    assert slip.side_margin(x, y, h, rho, polygon, to_ring, slants, winds=False) == exact


def _frame(rng):
    """A random orthonormal frame: e1, e2, axis (3,) each."""
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q[:, 0].copy(), q[:, 1].copy(), q[:, 2].copy()


def _plane(vertices, centre, e1, e2, axis):
    """x, y, h, rho of vertices in the ring's frame, with the float operations of slip._gather."""
    a, b, c = vertices.T
    x = a * e1[0] + b * e1[1] + c * e1[2] - (centre[0] * e1[0] + centre[1] * e1[1] + centre[2] * e1[2])
    y = a * e2[0] + b * e2[1] + c * e2[2] - (centre[0] * e2[0] + centre[1] * e2[1] + centre[2] * e2[2])
    h = a * axis[0] + b * axis[1] + c * axis[2] - (centre[0] * axis[0] + centre[1] * axis[1] + centre[2] * axis[2])
    return x, y, h, np.sqrt(x * x + y * y)


@pytest.mark.parametrize("seed", range(12))
def test_ring_margin_of_3d_vertices_equals_the_definition_over_both_sides(seed):
    """slip.ring_margin (plane coordinates gathered per side) is the smaller side's
    brute-force margin bit for bit; a floor above it gives a value in [margin, floor)."""
    rng = np.random.default_rng(100 + seed)
    e1, e2, axis = _frame(rng)
    centre = rng.normal(size=3)
    n = int(rng.integers(20, 400))
    vertices = centre + rng.uniform(-2.0, 2.0, (n, 3))
    side_a = rng.random(n) < rng.uniform(0.1, 0.9)
    side_b = ~side_a & (rng.random(n) < 0.9)  # some vertices on neither side (another component)
    polygon = _ring(rng, int(rng.integers(5, 40)))
    slants = slip.slide_slants(float(rng.choice([0.0, 30.0, 60.0])))
    x, y, h, rho = _plane(vertices, centre, e1, e2, axis)
    exact = min(slip.outside_distances(x[s], y[s], h[s], polygon, slants).min() for s in (side_a, side_b))
    assert slip.point_in_polygon(np.zeros((1, 2)), polygon)[0]  # it winds round Z: the radius shortcut holds
    counts = (int(side_a.sum()), int(side_b.sum()))
    args = (vertices, centre, e1, e2, axis, side_a, side_b, *counts, polygon, _to_ring(polygon), True, slants)
    assert slip.ring_margin(*args, -np.inf) == exact
    assert slip.ring_margin(*args, exact / 2) == exact
    if exact > 0:
        got = slip.ring_margin(*args, 2 * exact)
        assert exact <= got < 2 * exact
    assert slip.ring_margin(*args[:5], side_a, np.zeros(n, dtype=bool), counts[0], 0, *args[9:], -np.inf) == np.inf


def test_farthest_and_distance_from_origin_equal_numpy():
    rng = np.random.default_rng(7)
    n, k = 300, 9
    vertices = rng.normal(size=(n, 3))
    frames = [_frame(rng) for _ in range(k)]
    e1, e2 = (np.array([f[i] for f in frames]) for i in (0, 1))
    centres = rng.normal(size=(k, 3))
    side_a = rng.random((k, n)) < 0.4
    side_b = ~side_a & (rng.random((k, n)) < 0.8)
    side_b[3] = False  # an empty side
    far = slip.farthest(vertices, centres, e1, e2, side_a, side_b)
    for r in range(k):
        _, _, _, rho = _plane(vertices, centres[r], e1[r], e2[r], frames[r][2])
        for s, side in enumerate((side_a[r], side_b[r])):
            assert far[r, s] == (rho[side].max() if side.any() else -np.inf)
    polygons = [_ring(rng, int(rng.integers(5, 30)), centre=rng.uniform(-2, 2, 2)) for _ in range(k)]
    polygons.append(np.zeros((1, 2)))
    ptr = np.concatenate([[0], np.cumsum([len(p) for p in polygons])]).astype(np.int64)
    plane_xy = np.concatenate(polygons)
    rings = np.array([4, 0, 9, 2], dtype=np.int64)
    got = slip.distance_from_origin(ptr, rings, plane_xy)
    assert np.allclose(got[[0, 1, 3]], [_to_ring(polygons[r]) for r in (4, 0, 2)], rtol=0, atol=1e-15)
    assert got[2] == np.inf  # a single point: no segment


@pytest.mark.parametrize("seed", range(16))
def test_sector_radii_bound_how_far_a_point_is_outside(seed):
    """The slides' shortcut: round Z, a point p is inside where |p| < radii[sector(p)] and
    otherwise at most |p| - radii[sector(p)] from the polygon, for star-shaped polygons
    and for tangled ones (corners in random order) that still hold Z by the even-odd rule."""
    rng = np.random.default_rng(200 + seed)
    polygon = _ring(rng, int(rng.integers(5, 60)), wobble=0.6)
    if seed % 2:
        while True:
            corners = rng.uniform(-2.0, 2.0, (int(rng.integers(4, 30)), 2))
            polygon = np.vstack([corners, corners[:1]])
            if slip.point_in_polygon(np.zeros((1, 2)), polygon)[0]:
                break
    radii = slip._sector_radii(polygon, _to_ring(polygon))
    points = rng.uniform(-3.0, 3.0, (3000, 2))
    inside = slip.point_in_polygon(points, polygon)
    distance = slip.distance_to_polygon(points, polygon)
    sector = np.array([slip._sector(px, py) for px, py in points])
    slack = np.hypot(points[:, 0], points[:, 1]) - radii[sector]
    assert (distance[~inside] <= slack[~inside] + 1e-12).all()
    assert inside[slack < 0].all()
    assert (radii >= _to_ring(polygon) - 1e-15).all()


def test_sectors_follow_the_angle():
    angle = np.linspace(0.0, 2.0 * np.pi, 5000, endpoint=False)
    sector = np.array([slip._sector(np.cos(a), np.sin(a)) for a in angle])
    assert sector[0] == 0 and (np.diff(sector) >= 0).all() and set(sector.tolist()) == set(range(slip.SECTORS))
