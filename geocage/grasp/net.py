"""The net of points: the manipulator the paper uses to stand for the geodesic ball
(paper IV-D), placed on the original object.

Core functions only; no file I/O. Everything is in object units (the original mesh
normalised to bounding radius 1): :func:`net_of_points` takes lengths, and
:func:`place_net` converts the sizes params give in mean edge lengths of the noisy mesh.

The net of points imitates a deformable hand that makes contact over the whole
geodesic ball: "We created a small sphere for every vertex inside G_r(p) and moved it
along the normal direction by a fixed offset away from the object. Then, we gradually
shifted all spheres back towards the object along the normal direction until a small
threshold distance is achieved." The ball's vertices come from the *noisy* mesh, so
each is first carried to the nearest point of the *original* mesh, whose normal
(the angle-weighted pseudo-normal of the face, edge or vertex it lies on) gives the
direction.
Nearest points and normals come from :mod:`geocage.mesh.surface`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from geocage.mesh.surface import ConvexUnionQuery, check_points, surface_query


def net_of_points(object_vertices: np.ndarray, object_faces: np.ndarray, points: np.ndarray, *,
                  sphere_radius: float, offset: float, clearance: float,
                  step: float | None = None, max_outward: float | None = None,
                  refine_iterations: int = 12, parts=None,
                  return_index: bool = False):
    """Spheres of a net of points over the given surface points (paper IV-D).

    For each point: take the nearest point q of the original mesh and its outward
    normal n; put the sphere's centre at q + (sphere_radius + offset) n, i.e. its surface
    ``offset`` away from q; move it back along -n in steps of ``step`` while its
    clearance (signed distance from the sphere's surface to the object's surface,
    measured to the whole mesh, not only to q) stays at least ``clearance``; refine
    the last step by bisection. A sphere that already starts closer than ``clearance``
    (a concave spot where other parts of the object are near) is moved outwards in
    steps instead, up to ``max_outward`` beyond the offset, and dropped if it still
    cannot be placed.

    Parameters
    ----------
    object_vertices : (n, 3) float ; object_faces : (m, 3) int
        The original (closed) mesh, object units.
    points : (k, 3) float
        Surface points, e.g. the vertices of the best geodesic ball on the noisy mesh.
    sphere_radius : float
        Radius of every sphere, object units.
    offset : float
        Starting gap between a sphere's surface and the surface point, object units.
    clearance : float
        Target gap between the spheres' surfaces and the object, object units
        (0 <= clearance <= offset).
    step : float, optional
        Back-off step, object units; default offset / 50.
    max_outward : float, optional
        How far beyond ``offset`` a sphere may be pushed out; default ``offset``.
    refine_iterations : int
        Bisection iterations after the stepping (the final clearance is within
        step / 2**refine_iterations above the target).
    parts : list of ((k, 3) float, (f, 3) int), optional
        The object's convex parts (what the simulation collides with). If given, the
        clearance is measured to the mesh *and* to the parts, whichever is closer:
        the parts bridge concavities (by up to ``decomposition_stats``'
        ``max_excess``) and a sphere placed against the mesh alone can start inside
        them. The direction still comes from the mesh's normal.
    return_index : bool
        Also return the indices (into ``points``) of the spheres kept.

    Returns
    -------
    centres : (j, 3) float
        Sphere centres, object units (j <= k; dropped spheres are left out).
    radii : (j,) float
        Sphere radii.
    index : (j,) int
        Only with ``return_index``.
    """
    points, step, max_outward = _net_options(points, sphere_radius, offset, clearance, step, max_outward)
    base, normals, gap = _surface_gap(object_vertices, object_faces, points, parts, sphere_radius)
    t = np.full(len(points), float(offset))
    current = gap(np.arange(len(points)), t)
    kept = _push_out(gap, t, current, offset=offset, clearance=clearance, step=step, max_outward=max_outward)
    low = _back_off(gap, t, current, kept, clearance=clearance, step=step)
    _bisect(gap, t, low, kept, clearance=clearance, iterations=refine_iterations)
    index = np.arange(len(points))[kept]
    centres = base[index] + (sphere_radius + t[index])[:, None] * normals[index]
    radii = np.full(len(index), float(sphere_radius))
    if return_index:
        return centres, radii, index
    return centres, radii


def _net_options(points: np.ndarray, sphere_radius: float, offset: float, clearance: float,
                 step: float | None, max_outward: float | None) -> tuple[np.ndarray, float, float]:
    """Check net_of_points' arguments: the points as (k, 3) float, the back-off step and the
    outward limit (object units) with their defaults (offset / 50 and offset)."""
    points = check_points(points)
    if sphere_radius <= 0:
        raise ValueError(f"sphere_radius must be > 0, got {sphere_radius}")
    if not 0 <= clearance <= offset:
        raise ValueError(f"need 0 <= clearance <= offset, got clearance {clearance}, offset {offset}")
    step = offset / 50.0 if step is None else float(step)
    max_outward = offset if max_outward is None else float(max_outward)
    if step <= 0:
        raise ValueError(f"step must be > 0, got {step}")
    return points, step, max_outward


def _surface_gap(object_vertices: np.ndarray, object_faces: np.ndarray, points: np.ndarray, parts,
                 sphere_radius: float):
    """The points' nearest points on the mesh ``base`` (k, 3) and its outward unit
    ``normals`` there (k, 3), and ``gap(indices, t)``: the clearance ((j,) float, object
    units) of the spheres over ``base[indices]`` whose surfaces lie ``t`` ((j,) float) out
    along the normals: the signed distance of the centre to the mesh (or to the parts'
    hulls, whichever is closer) less the radius."""
    surface = surface_query(object_vertices, object_faces)
    hulls = ConvexUnionQuery(parts) if parts is not None else None
    base, normals, _ = surface.closest(points)

    def gap(indices: np.ndarray, t: np.ndarray) -> np.ndarray:
        centres = base[indices] + (sphere_radius + t)[:, None] * normals[indices]
        distance = surface.signed_distance(centres)
        if hulls is not None:
            distance = np.minimum(distance, hulls.signed_distance(centres))
        return distance - sphere_radius

    return base, normals, gap


def _push_out(gap, t: np.ndarray, current: np.ndarray, *, offset: float, clearance: float, step: float,
              max_outward: float) -> np.ndarray:
    """Move the spheres that start closer than ``clearance`` outwards in steps of ``step``,
    up to ``max_outward`` beyond ``offset``, updating their offsets ``t`` and clearances
    ``current`` ((k,) float, object units) in place. Returns (k,) bool: the spheres kept
    (those still too close are dropped)."""
    everyone = np.arange(len(t))
    pushed = 0.0
    close = everyone[current < clearance]
    while len(close) and pushed < max_outward - 1e-12:
        pushed = min(pushed + step, max_outward)
        t[close] = offset + pushed
        current[close] = gap(close, t[close])
        close = close[current[close] < clearance]
    kept = np.ones(len(t), dtype=bool)
    kept[close] = False
    return kept


def _back_off(gap, t: np.ndarray, current: np.ndarray, kept: np.ndarray, *, clearance: float,
              step: float) -> np.ndarray:
    """Move the kept spheres back towards the object in steps of ``step`` while their
    clearance stays at least ``clearance`` and their offset ``t`` non-negative, updating
    ``t`` and ``current`` ((k,) float) in place. Returns ``low`` (k,) float: the first
    offset found too close (-inf where none was tried)."""
    low = np.full(len(t), -np.inf)
    active = np.arange(len(t))[kept]
    while len(active):
        trial = t[active] - step
        ok = trial >= 0.0
        trial = np.maximum(trial, 0.0)
        trial_gap = gap(active, trial)
        good = ok & (trial_gap >= clearance)
        t[active[good]] = trial[good]
        current[active[good]] = trial_gap[good]
        stopped = active[~good]
        low[stopped] = trial[~good]
        active = active[good]
    return low


def _bisect(gap, t: np.ndarray, low: np.ndarray, kept: np.ndarray, *, clearance: float, iterations: int) -> None:
    """Refine the kept spheres' offsets ``t`` ((k,) float) in place by ``iterations``
    bisections between ``low`` (too close) and ``t`` (far enough)."""
    refine = np.arange(len(t))[kept & np.isfinite(low) & (low < t)]
    for _ in range(iterations):
        if not len(refine):
            break
        middle = 0.5 * (low[refine] + t[refine])
        middle_gap = gap(refine, middle)
        good = middle_gap >= clearance
        t[refine[good]] = middle[good]
        low[refine[~good]] = middle[~good]


NET = "net"


class NetGrasp(NamedTuple):
    """A net of points placed over the best ball (:func:`place_net`), object units."""

    support: np.ndarray  # (s,) int: the noisy mesh's vertices the spheres were placed over
    centres: np.ndarray  # (j, 3) float, j <= s: the spheres that could be placed
    radii: np.ndarray  # (j,) float
    base_position: np.ndarray  # (3,) float: the centres' mean, or the grasp point if none was placed

    @property
    def placed(self) -> bool:
        """At least one sphere lies outside the object (else the hand is empty)."""
        return len(self.centres) > 0

    def fields(self) -> dict:
        """The net's fields of ``grasp.json`` (JSON-serialisable)."""
        return {"base_position": self.base_position.tolist(), "base_orientation": [0, 0, 0, 1],
                "spheres": {"centres": self.centres.tolist(), "radii": self.radii.tolist()},
                "support_vertices": int(len(self.support)), "placed": bool(self.placed)}


def place_net(original_vertices: np.ndarray, original_faces: np.ndarray, noisy_vertices: np.ndarray,
              ball: np.ndarray, path: np.ndarray, cage: str, point: np.ndarray, *, edge: float,
              sphere_radius: float, offset: float, clearance: float, band: float, parts=None) -> NetGrasp:
    """The net of points of a grasp (paper IV-D): spheres over the ball's vertices (``cage``
    "S2") or over those within ``band`` of the ball's path (S1, :func:`path_band`).

    Parameters
    ----------
    original_vertices : (n, 3) float ; original_faces : (m, 3) int
        The original mesh, object units.
    noisy_vertices : (v, 3) float
        The noisy mesh's vertices, which ``ball`` (b,) int and ``path`` (l,) int index.
    cage : {"S1", "S2"}
    point : (3,) float
        The grasp point on the original mesh: the base position of a net with no sphere.
    edge : float
        The noisy mesh's mean edge length, object units: ``sphere_radius``, ``offset``,
        ``clearance`` and ``band`` are given in it (as for :func:`net_of_points`).
    parts : list of ((k, 3) float, (f, 3) int), optional
        The convex parts, as for :func:`net_of_points`.
    """
    support = ball if cage == "S2" else path_band(noisy_vertices, ball, path, band * edge)
    centres, radii = net_of_points(
        original_vertices, original_faces, noisy_vertices[support], sphere_radius=sphere_radius * edge,
        offset=offset * edge, clearance=clearance * edge, parts=parts)
    placed = len(centres) > 0
    return NetGrasp(support, centres, radii, np.mean(centres, axis=0) if placed else point)


def path_band(vertices: np.ndarray, ball: np.ndarray, path: np.ndarray, width: float) -> np.ndarray:
    """Indices of the ball's vertices within ``width`` of a vertex of the path, (k,) int.

    vertices : (n, 3) float ; ball, path : vertex indices. This is the paper's "vertices
    on the mesh close to the path P_r(p)" for a circle-caging net."""
    from scipy.spatial import cKDTree

    if len(path) == 0:
        return np.zeros(0, dtype=np.int64)
    distance, _ = cKDTree(vertices[path]).query(vertices[ball], k=1)
    return np.sort(ball[distance <= width])
