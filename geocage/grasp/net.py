"""Synthesize: place the hand on the original object (paper IV-D), net of points.

Core functions only; no file I/O. Everything is in object units (the original mesh
normalised to bounding radius 1); the caller converts sizes given in mean edge
lengths into lengths before calling.

The net of points imitates a deformable hand that makes contact over the whole
geodesic ball: "We created a small sphere for every vertex inside G_r(p) and moved it
along the normal direction by a fixed offset away from the object. Then, we gradually
shifted all spheres back towards the object along the normal direction until a small
threshold distance is achieved." The ball's vertices come from the *noisy* mesh, so
each is first carried to the nearest point of the *original* mesh, whose normal
(the angle-weighted pseudo-normal of the face, edge or vertex it lies on) gives the
direction.

Surface queries use open3d's RaycastingScene (trimesh's proximity needs rtree, which
the project does not install) to find the nearest triangle, then recompute the point
on that triangle in float64.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation
from geocage.mesh.surface import ConvexUnionQuery
from geocage.mesh.surface import _check_points
from geocage.mesh.surface import surface_query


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
    points = _check_points(points)
    if sphere_radius <= 0:
        raise ValueError(f"sphere_radius must be > 0, got {sphere_radius}")
    if not 0 <= clearance <= offset:
        raise ValueError(f"need 0 <= clearance <= offset, got clearance {clearance}, offset {offset}")
    step = offset / 50.0 if step is None else float(step)
    max_outward = offset if max_outward is None else float(max_outward)
    if step <= 0:
        raise ValueError(f"step must be > 0, got {step}")

    surface = surface_query(object_vertices, object_faces)
    hulls = ConvexUnionQuery(parts) if parts is not None else None
    base, normals, _ = surface.closest(points)

    def gap(indices: np.ndarray, t: np.ndarray) -> np.ndarray:
        centres = base[indices] + (sphere_radius + t)[:, None] * normals[indices]
        distance = surface.signed_distance(centres)
        if hulls is not None:
            distance = np.minimum(distance, hulls.signed_distance(centres))
        return distance - sphere_radius

    n = len(points)
    t = np.full(n, float(offset))
    everyone = np.arange(n)
    current = gap(everyone, t)

    # too close from the start: push outwards
    pushed = 0.0
    close = everyone[current < clearance]
    while len(close) and pushed < max_outward - 1e-12:
        pushed = min(pushed + step, max_outward)
        t[close] = offset + pushed
        current[close] = gap(close, t[close])
        close = close[current[close] < clearance]
    kept = np.ones(n, dtype=bool)
    kept[close] = False

    # back off in steps; `low` is the first position that is too close
    low = np.full(n, -np.inf)
    active = everyone[kept]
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

    # bisection between low (too close) and t (far enough)
    refine = everyone[kept & np.isfinite(low) & (low < t)]
    for _ in range(refine_iterations):
        if not len(refine):
            break
        middle = 0.5 * (low[refine] + t[refine])
        middle_gap = gap(refine, middle)
        good = middle_gap >= clearance
        t[refine[good]] = middle[good]
        low[refine[~good]] = middle[~good]

    index = everyone[kept]
    centres = base[index] + (sphere_radius + t[index])[:, None] * normals[index]
    radii = np.full(len(index), float(sphere_radius))
    if return_index:
        return centres, radii, index
    return centres, radii


def hand_base_pose(point: np.ndarray, normal: np.ndarray, axis: np.ndarray | None = None, *,
                   distance: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A hand-base frame over a surface point: z along the outward normal.

    Parameters
    ----------
    point : (3,) float
        Grasp centre on the surface.
    normal : (3,) float
        Outward surface normal there (need not be unit).
    axis : (3,) float, optional
        Direction for the frame's x axis (e.g. along the stretched fingers, chosen
        orthogonal to the ball's main axis for circle cages); projected onto the plane
        orthogonal to the normal. Default: the world axis least aligned with the
        normal, projected likewise (deterministic).
    distance : float
        Place the base this far from ``point`` along the normal.

    Returns
    -------
    position : (3,) float
    quaternion : (4,) float, xyzw
    """
    point = np.asarray(point, dtype=np.float64).reshape(3)
    z = np.asarray(normal, dtype=np.float64).reshape(3)
    if np.linalg.norm(z) == 0:
        raise ValueError("normal must be non-zero")
    z = z / np.linalg.norm(z)
    if axis is None:
        axis = np.eye(3)[np.argmin(np.abs(z))]
    x = np.asarray(axis, dtype=np.float64).reshape(3)
    x = x - np.dot(x, z) * z
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("axis must not be parallel to the normal")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    rotation = Rotation.from_matrix(np.column_stack([x, y, z]))
    return point + distance * z, rotation.as_quat()


NET = "net"


def path_band(vertices: np.ndarray, ball: np.ndarray, path: np.ndarray, width: float) -> np.ndarray:
    """Indices of the ball's vertices within ``width`` of a vertex of the path, (k,) int.

    vertices : (n, 3) float ; ball, path : vertex indices. This is the paper's "vertices
    on the mesh close to the path P_r(p)" for a circle-caging net."""
    from scipy.spatial import cKDTree

    if len(path) == 0:
        return np.zeros(0, dtype=np.int64)
    distance, _ = cKDTree(vertices[path]).query(vertices[ball], k=1)
    return np.sort(ball[distance <= width])
