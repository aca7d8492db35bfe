"""geocage.slip: the compiled slip margin of one side equals the brute-force definition bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from geocage import slip


def _ring(rng, sides: int, centre=(0.0, 0.0), wobble: float = 0.3) -> np.ndarray:
    """A closed, star-shaped polygon (sides + 1, 2) round ``centre``, radius 1 +- wobble."""
    angle = np.sort(rng.uniform(0.0, 2.0 * np.pi, sides))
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
