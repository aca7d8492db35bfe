"""The winding path P_r(p) of every geodesic ball and its winding angles (paper Sec. IV-C, Fig. 5).

Pure functions on arrays; coordinates in object units, angles in radians. The paths are
walked in compiled loops (geocage/scores/winding_kernels.py), everything else is numpy over
all crossings at once; the numpy walk, every centre one face per numpy step, is kept as the
reference (``compiled=False``).

Definitions (what the code computes, exactly)
---------------------------------------------
Z_r(p), A_r(p): centre of mass and principal axis of the ball's vertices
(geocage.scores.geodesic.ball_moments and principal_axes, as geocage.scores.scoring uses them).
Let ``d(v) = (x_v - Z) . A`` and call v positive when d(v) >= 0.
A *crossing face* is a ball face (all three vertices in G_r(p)) whose vertices are not all
on one side. It meets the plane Pi (through Z, normal A) in one segment, a *link*, from
the crossing point on its edge that goes positive -> negative in the face's vertex order
to the crossing point on its edge that goes negative -> positive; edge (u, w) crosses at
x_u + t (x_w - x_u), t = d(u) / (d(u) - d(w)). The link of the face across a link's
second edge follows it, so links chain into the pieces of the polygon Pi ∩ G_r(p), open
paths or closed loops; a chain ends where the next face is not in the ball, and at
boundary, non-manifold and inconsistently oriented edges.

P_r(p) is the chain through a *seed* face: from q = p, while no crossing face has q as a
vertex, step to q's ball neighbour of smallest |d| (lowest index on a tie) if its |d| is
smaller than |d(q)|; the seed is the lowest-index crossing face at the vertex reached or,
if the descent stalls at a local minimum of |d| (seen only with balls covering most of a
mesh), the crossing face whose centroid is nearest to x_p. The chain is followed from the
seed forward and backward until it ends or comes back to the seed (a closed loop).
As an edge path P_r(p) is, for each crossing edge in chain order, its end nearer to Pi
(smaller |d|, lower index on a tie), repeats dropped; consecutive vertices are joined by a
mesh edge, and a closed path ends where it began.

Winding angles, all in the plane Pi, about Z:

``endpoints`` (the paper's formula, as this project has always read it): 2 pi if P_r(p) is a
closed loop, else ``2 pi - Angle_Z(a, b)``, a and b the first and last crossing points of
the path projected on Pi and Angle their unsigned angle at Z in [0, pi]; in [pi, 2 pi].

``paper`` (the paper's words taken literally: "the projections of the end-points of
P_r(p)"): ``2 pi - Angle_Z(a, b)`` with a and b the first and last distinct *vertices* of
the edge path, and no special case for closed loops (a loop's path is opened at its seed,
so its first and last vertices are neighbours on the loop and W falls short of 2 pi by
about 2 pi / its vertex count); pi for a path of fewer than two vertices.

``swept`` (the quantity the paper approximates): |sum over the links of the signed angle
each subtends at Z about A|, capped at 2 pi, i.e. the unwrapped polar-angle sweep of the
projected path; in [0, 2 pi], 2 pi for a loop around the axis, 0 for one that is not.
It is ill-defined when the path runs through Z, as on an exactly flat ball, where Z lies
on the surface: the polar angle jumps there; the endpoint formula gives pi as it should.

A ball with no link (a single vertex, or no face crossing Pi) gets W = pi (endpoints,
paper) and 0 (swept).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from geocage.scores import winding_kernels

TWO_PI = 2.0 * np.pi


@dataclass
class WindingPaths:
    """The winding paths of every centre (t crossing points in all).

    Attributes
    ----------
    endpoints, swept, paper : (n,) float64
        The three winding angles of the module doc.
    closed : (n,) bool
        P_r(p) is a closed loop.
    perimeter : (n,) float64
        Length of the projected crossing-point polygon (closed loops: all the way round).
    ptr : (n + 1,) int64
        Centre p's crossing points are ``ptr[p]:ptr[p + 1]``, in path order; a closed
        loop's last entry repeats its first.
    vertex : (t,) int64
        The path vertex of each crossing (consecutive repeats included).
    edge_u, edge_w : (t,) int64
        The crossed mesh edge of each crossing point.
    plane_x, plane_y : (t,) float64
        Crossing points in Pi: coordinates along (e1, e2) of :func:`plane_frames`, origin Z
        (``plane_xy``: the two as (t, 2)).
    """

    endpoints: np.ndarray
    swept: np.ndarray
    paper: np.ndarray
    closed: np.ndarray
    perimeter: np.ndarray
    ptr: np.ndarray
    vertex: np.ndarray
    edge_u: np.ndarray
    edge_w: np.ndarray
    plane_x: np.ndarray
    plane_y: np.ndarray

    @cached_property
    def plane_xy(self) -> np.ndarray:
        return np.column_stack([self.plane_x, self.plane_y])

    def crossings(self, p: int) -> slice:
        """The crossing points of centre p; for a closed loop without the repeated last one."""
        stop = int(self.ptr[p + 1]) - (1 if self.closed[p] else 0)
        return slice(int(self.ptr[p]), stop)


def face_twins(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Face across each edge, for consistently oriented manifold edges; -1 elsewhere.

    Edge k of face f goes from faces[f, k] to faces[f, (k + 1) % 3]. Its twin is the only
    face holding the reversed half-edge, provided that half-edge and its reverse are
    both unique. Returns twin faces (m, 3) int64 and the slot of the reversed edge in
    the twin face (m, 3) int64 (-1 where there is no twin).
    """
    start = faces.ravel()
    end = faces[:, [1, 2, 0]].ravel()
    key = start * n_vertices + end
    order = np.argsort(key, kind="stable")
    ordered = key[order]
    # each half-edge's run of equal keys in sorted order: unique exactly when the run has one
    new_run = np.concatenate([[True], ordered[1:] != ordered[:-1]]) if len(key) else np.zeros(0, dtype=bool)
    run_start = np.nonzero(new_run)[0]
    run_count = np.diff(np.append(run_start, len(key)))
    single = np.empty(len(key), dtype=bool)
    single[order] = np.repeat(run_count == 1, run_count)
    reverse = end * n_vertices + start
    pos = np.minimum(np.searchsorted(ordered, reverse), max(len(key) - 1, 0))
    ok = (ordered[pos] == reverse) & single[order[pos]] & single if len(key) else single
    half = np.full(len(key), -1, dtype=np.int64)
    half[ok] = order[pos[ok]]
    twin = np.where(half >= 0, half // 3, -1).reshape(-1, 3)
    slot = np.where(half >= 0, half % 3, -1).reshape(-1, 3)
    return twin, slot


class _Planes:
    """Heights d(v) = (x_v - Z_p) . A_p of vertices over the centres' planes.

    Always evaluated as ((x a_x + y a_y) + z a_z) - Z_p . A_p, elementwise, so that a
    vertex's side of a plane never depends on which step, or which array shape, asked.
    """

    def __init__(self, vertices: np.ndarray, centres: np.ndarray, axes: np.ndarray):
        self.x, self.y, self.z = (np.ascontiguousarray(column) for column in vertices.T)
        self.ax, self.ay, self.az = (np.ascontiguousarray(column) for column in axes.T)
        self.offset = np.einsum("ij,ij->i", centres, axes)

    def __call__(self, p: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Heights of v[i] over the plane of p[i]; (k,)."""
        return self.x[v] * self.ax[p] + self.y[v] * self.ay[p] + self.z[v] * self.az[p] - self.offset[p]

    def walker(self, p: np.ndarray) -> np.ndarray:
        """(k, 4) plane coefficients for :meth:`step`, gathered once per walker."""
        return np.stack([self.ax[p], self.ay[p], self.az[p], self.offset[p]], axis=1)

    def step(self, coefficients: np.ndarray, v: np.ndarray) -> np.ndarray:
        """:meth:`__call__` with the coefficients of :meth:`walker`; the same values."""
        return (self.x[v] * coefficients[:, 0] + self.y[v] * coefficients[:, 1] + self.z[v] * coefficients[:, 2]
                - coefficients[:, 3])


def plane_frames(axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal (e1, e2) spanning each plane, e1 x e2 = A; two (n, 3) arrays."""
    reference = np.eye(3)[np.argmin(np.abs(axes), axis=1)]
    e1 = np.cross(axes, reference)
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    return e1, np.cross(axes, e1)


def _wrap(angle: np.ndarray) -> np.ndarray:
    """A difference of two polar angles (in (-2 pi, 2 pi)) brought to [-pi, pi)."""
    return np.where(angle >= np.pi, angle - TWO_PI, np.where(angle < -np.pi, angle + TWO_PI, angle))


def _ranges(start: np.ndarray, count: np.ndarray) -> np.ndarray:
    """Concatenation of arange(start[i], start[i] + count[i]); start, count (k,) int64 ->
    (count.sum(),) int64."""
    offset = np.cumsum(count) - count
    return np.repeat(start - offset, count) + np.arange(int(count.sum()))


def unique_crossings(ptr: np.ndarray, closed: np.ndarray, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The crossing points of the paths of centres (k,) int64, each once (a closed loop's
    repeated last one left out), as in :meth:`WindingPaths.crossings`.

    ptr : (n + 1,) int64 and closed : (n,) bool of a :class:`WindingPaths`. Returns the
    position in ``centres`` of each point's centre (t,) int64 and its row (t,) int64, in
    path order.
    """
    count = ptr[centres + 1] - closed[centres] - ptr[centres]
    return np.repeat(np.arange(len(centres)), count), _ranges(ptr[centres], count)


class _VertexFaces:
    """Faces around each vertex (CSR)."""

    def __init__(self, faces: np.ndarray, n: int):
        order = np.argsort(faces.ravel(), kind="stable")
        self.face = order // 3
        self.first = np.searchsorted(faces.ravel()[order], np.arange(n + 1))

    def pairs(self, centre: np.ndarray, vertex: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        count = self.first[vertex + 1] - self.first[vertex]
        return np.repeat(centre, count), self.face[_ranges(self.first[vertex], count)]


def _straddles(positive: np.ndarray) -> np.ndarray:
    """Faces whose corners are not all on one side of the plane: (k, 3) bool (corner
    height >= 0) -> (k,) bool."""
    return positive.any(axis=1) & ~positive.all(axis=1)


def _crossing_faces_at(centre, vertex, faces, around, balls, planes):
    """Lowest-index crossing face (submesh face with vertices on both sides of the
    plane) at each (centre, vertex) pair; (k,) int64, len(faces) where there is none."""
    pair, face = around.pairs(np.arange(len(centre)), vertex)
    who = np.repeat(centre[pair], 3)
    corner = faces[face].ravel()
    inside = balls.contains_pairs(who, corner).reshape(-1, 3).all(axis=1)
    positive = (planes(who, corner) >= 0).reshape(-1, 3)
    crossing = inside & _straddles(positive)
    best = np.full(len(centre), len(faces))
    np.minimum.at(best, pair[crossing], face[crossing])
    return best


def _plane_arrays(planes: _Planes) -> tuple:
    """What the compiled kernels read of the planes and of the balls, in their argument order."""
    return (planes.x, planes.y, planes.z, planes.ax, planes.ay, planes.az, planes.offset)


def _ball_arrays(balls) -> tuple:
    return (balls.node_map(), balls.words, balls.cluster_of, balls.bit_of)


def seed_faces(balls, faces, neighbours, vertices, planes) -> np.ndarray:
    """Seed face of every centre's winding path; (n,) int64, -1 when the ball has none.

    The descent of :func:`seed_faces_numpy` (its docstring has the definition), one centre
    at a time in a compiled loop; a stalled descent's seed as there.
    """
    around = _VertexFaces(faces, balls.n_vertices)
    seed = winding_kernels.seed_kernel(*_plane_arrays(planes), neighbours, faces, around.first,
                                       around.face, *_ball_arrays(balls))
    stalled = np.nonzero(seed == winding_kernels.STALLED)[0]
    if len(stalled):
        seed[stalled] = _nearest_crossing_faces(stalled, faces, balls, vertices, planes, compiled=True)
    return seed


def walk_chains(seed, edges: "_SeedEdges", faces, twins, slots, balls, planes,
                whole=None) -> tuple["_Walk", np.ndarray]:
    """:func:`walk_chains_numpy` in a compiled loop, one centre at a time: the same rows
    (in another order, which nothing downstream depends on) and the same ``closed``.
    ``whole`` (n,) bool: the balls that are their centre's whole component, if known; those
    that share a plane bit for bit trace each piece of it once (:func:`walk_groups`)."""
    twin_code = np.where(twins >= 0, twins * 3 + slots, -1).ravel()
    group = walk_groups(planes, whole, seed) if whole is not None else np.full(len(seed), -1, dtype=np.int64)
    ints, heights, closed = winding_kernels.walk_kernel(
        seed, edges.p, edges.k, edges.u, edges.w, edges.d_u, edges.d_w, np.ascontiguousarray(faces.ravel()),
        twin_code, *_plane_arrays(planes), *_ball_arrays(balls), group)
    return _Walk(who=ints[0], forward=ints[1], u=ints[2], w=ints[3], d_u=heights[0], d_w=heights[1],
                 step=ints[4]), closed


def walk_groups(planes, whole: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """Groups of centres whose walks cut the same pieces: balls that are their centre's whole
    component (``whole``, (n,) bool) with a seed face and the same plane, bit for bit (as at
    scale 1, where every ball is the object). (n,) int64 group numbers, the largest group
    first, for the winding_kernels.PIECE_GROUPS largest groups of two or more; -1 elsewhere."""
    group = np.full(len(seed), -1, dtype=np.int64)
    who = np.nonzero(whole & (seed >= 0))[0]
    if len(who) < 2:
        return group
    bits = [np.ascontiguousarray(a[who]).view(np.uint64) for a in (planes.ax, planes.ay, planes.az, planes.offset)]
    order = np.lexsort(bits[::-1])
    key = np.stack([b[order] for b in bits], axis=1)
    new = np.concatenate([[True], (key[1:] != key[:-1]).any(axis=1)])
    inverse = np.empty(len(who), dtype=np.int64)
    inverse[order] = np.cumsum(new) - 1
    counts = np.bincount(inverse)
    largest = np.lexsort((np.arange(len(counts)), -counts))[:winding_kernels.PIECE_GROUPS]
    largest = largest[counts[largest] >= 2]
    number = np.full(len(counts), -1, dtype=np.int64)
    number[largest] = np.arange(len(largest))
    group[who] = number[inverse]
    return group


def seed_faces_numpy(balls, faces, neighbours, vertices, planes) -> np.ndarray:
    """Seed face of every centre's winding path; (n,) int64, -1 when the ball has none
    (the numpy reference of :func:`seed_faces`, one descent step of every centre per call).

    From q = p: while no crossing face has q as a vertex, step to q's ball neighbour of
    smallest |d| (lowest index on a tie) if that |d| is smaller than |d(q)|. The seed is
    the lowest-index crossing face at the vertex reached or, where that descent stalls
    (a local minimum of |d| with no crossing face, seen only when balls cover most of
    the mesh), the crossing face whose centroid is nearest to x_p.
    """
    n, m = balls.n_vertices, len(faces)
    around = _VertexFaces(faces, n)
    seed = np.full(n, -1, dtype=np.int64)
    centre, vertex = np.arange(n), np.arange(n)
    height = planes(centre, vertex)
    width = neighbours.shape[1] - 1
    stalled = []
    while len(centre):
        step = neighbours[vertex, 1:].ravel()
        who = np.repeat(centre, width)
        ok = step < n
        ok[ok] = balls.contains_pairs(who[ok], step[ok])
        h = np.full(len(step), np.inf)
        h[ok] = planes(who[ok], step[ok])
        # a crossing face at q needs a ball neighbour on the other side of the plane
        other_side = ((h >= 0) != np.repeat(height >= 0, width)) & ok
        check = np.nonzero(other_side.reshape(-1, width).any(axis=1))[0]
        found = np.zeros(len(centre), dtype=bool)
        if len(check):
            best = _crossing_faces_at(centre[check], vertex[check], faces, around, balls, planes)
            found[check] = best < m
            seed[centre[check[best < m]]] = best[best < m]
        h = np.abs(h).reshape(-1, width)
        low = h.min(axis=1)
        nearest = np.where(h == low[:, None], step.reshape(-1, width), n).min(axis=1)
        moves = ~found & (low < np.abs(height))
        stalled.append(centre[~found & ~moves])
        centre, vertex = centre[moves], nearest[moves]
        height = planes(centre, vertex)
    stalled = np.concatenate(stalled)
    if len(stalled):
        seed[stalled] = _nearest_crossing_faces(stalled, faces, balls, vertices, planes)
    return seed


def _nearest_crossing_faces(centre, faces, balls, vertices, planes, compiled: bool = False):
    """Crossing face whose centroid is nearest to x_p, for each centre p; (k,) int64, -1
    when the ball has none (ties: the lower face index). ``compiled``: each centre's
    candidates tested in a compiled loop rather than as numpy pairs; the same faces.

    A crossing face's heights span an interval of at most its longest edge around 0, so
    only faces whose centroid is that close to the plane are tested. Centres that share
    a plane (balls that cover a whole component have the same Z and A) share that test.
    """
    m = len(faces)
    corner = vertices[faces]
    centroid = corner.mean(axis=1)
    reach = np.linalg.norm(corner - np.roll(corner, 1, axis=1), axis=2).max(axis=1) * (1 + 1e-9)
    seed = np.full(len(centre), -1, dtype=np.int64)
    unique, group = np.unique(planes.walker(centre), axis=0, return_inverse=True)
    group = group.ravel()
    # (plane, face) pairs near the plane, a chunk of planes at a time
    chunk = max(1, 2**21 // m)
    pair_plane, pair_face = [], []
    for start in range(0, len(unique), chunk):
        plane = unique[start:start + chunk]
        near = np.abs(centroid @ plane[:, :3].T - plane[:, 3])
        face, j = np.nonzero(near <= reach[:, None])
        pair_plane.append(j + start)
        pair_face.append(face)
    pair_plane, pair_face = np.concatenate(pair_plane), np.concatenate(pair_face)
    # crossing the plane (same heights as the walk: one representative centre per plane)
    representative = np.zeros(len(unique), dtype=np.int64)
    representative[group[::-1]] = centre[::-1]
    who = np.repeat(representative[pair_plane], 3)
    positive = (planes(who, faces[pair_face].ravel()) >= 0).reshape(-1, 3)
    crossing = _straddles(positive)
    pair_plane, pair_face = pair_plane[crossing], pair_face[crossing]
    # every centre with every crossing face of its plane, kept where the face is in its ball
    order = np.argsort(pair_plane, kind="stable")
    pair_plane, pair_face = pair_plane[order], pair_face[order]
    start_of = np.searchsorted(pair_plane, np.arange(len(unique)))
    count_of = np.searchsorted(pair_plane, np.arange(len(unique)), side="right") - start_of
    if compiled:
        return winding_kernels.nearest_face_kernel(centre, start_of[group], count_of[group], pair_face, faces,
                                                   centroid, vertices, *_ball_arrays(balls))
    counts = count_of[group]
    j = np.repeat(np.arange(len(centre)), counts)
    face = pair_face[_ranges(start_of[group], counts)]
    inside = balls.contains_pairs(np.repeat(centre[j], 3), faces[face].ravel()).reshape(-1, 3).all(axis=1)
    face, j = face[inside], j[inside]
    gap = ((centroid[face] - vertices[centre[j]]) ** 2).sum(axis=1)
    order = np.lexsort((face, gap, j))
    first = order[np.concatenate([[True], j[order][1:] != j[order][:-1]])] if len(order) else order
    seed[j[first]] = face[first]
    return seed


class _SeedEdges(NamedTuple):
    """The two crossing edges of every seed face: all exit edges (+ to -, where the seed's
    link starts), then all entry edges (- to +, where it ends).

    Attributes
    ----------
    p : (s,) int64
        Centres that have a seed face.
    who : (2 s,) int64
        Centre of each edge (``p`` twice).
    k : (2 s,) int64
        Slot of the edge in the seed face (edge k runs from corner k to corner k + 1).
    u, w : (2 s,) int64
        The edge's ends in the face's vertex order.
    d_u, d_w : (2 s,) float64
        Their heights over the centre's plane.
    """

    p: np.ndarray
    who: np.ndarray
    k: np.ndarray
    u: np.ndarray
    w: np.ndarray
    d_u: np.ndarray
    d_w: np.ndarray


class _Walk(NamedTuple):
    """The crossing edges the walkers stepped across, one row per step of one walker
    (r rows, in step order, then walker order).

    Attributes
    ----------
    who : (r,) int64
        The walker's centre.
    forward : (r,) int64
        1 for the forward walker (across entry edges), 0 for the backward one.
    u, w : (r,) int64
        The crossed edge's ends (u positive or negative as the link's orientation says).
    d_u, d_w : (r,) float64
        Their heights.
    step : (r,) int64
        Steps from the seed face, 0 for the first face after it.
    """

    who: np.ndarray
    forward: np.ndarray
    u: np.ndarray
    w: np.ndarray
    d_u: np.ndarray
    d_w: np.ndarray
    step: np.ndarray


class _Crossings(NamedTuple):
    """Every crossing point of every path (the walk's and the seeds'), unordered, with its
    row in path order (t points in all).

    Attributes
    ----------
    owner : (t,) int64
        Centre of each crossing.
    edge_u, edge_w : (t,) int64
        The crossed edge.
    d_u, d_w : (t,) float64
        Heights of its ends.
    place : (t,) int64
        Row of the crossing in the path-order arrays (``ptr[owner]`` + rank in the path).
    length : (n,) int64
        Crossings per centre (a closed loop's repeated last one included).
    ptr : (n + 1,) int64
        CSR offsets of the paths, ``cumsum(length)`` after a 0.
    """

    owner: np.ndarray
    edge_u: np.ndarray
    edge_w: np.ndarray
    d_u: np.ndarray
    d_w: np.ndarray
    place: np.ndarray
    length: np.ndarray
    ptr: np.ndarray


def winding_paths(vertices, faces, twins, slots, balls, neighbours, centres, axes, compiled: bool = True,
                  frames=None, whole=None):
    """Walk every centre's winding path from its seed face along the plane, both ways.

    Two walkers per centre (forward across entry edges, backward across exit edges) only
    decide the crossing edges, in compiled loops (geocage/scores/winding_kernels.py; with
    ``compiled=False`` the numpy reference, every walker one face per numpy step); the
    crossing points, turns and path vertices are computed afterwards in one numpy pass.
    Both give the same bytes. ``frames``: :func:`plane_frames` of ``axes``, if already
    known (the numpy reference computes its own); ``whole``: (n,) bool, the balls that are
    their centre's whole component, if known (the compiled walk then traces each piece of a
    plane they share once). Returns a :class:`WindingPaths`.
    """
    n = len(vertices)
    planes = _Planes(vertices, centres, axes)
    seeding, walking = (seed_faces, walk_chains) if compiled else (seed_faces_numpy, walk_chains_numpy)
    seed = seeding(balls, faces, neighbours, vertices, planes)
    edges = _seed_edges(seed, faces, planes)
    walk, closed = walking(seed, edges, faces, twins, slots, balls, planes, *([whole] if compiled else []))
    if compiled:
        frames = plane_frames(axes) if frames is None else frames
        e1, e2 = frames
        ptr, length, path, cross_u, cross_w, plane_x, plane_y = winding_kernels.path_kernel(
            walk.who, walk.forward, walk.u, walk.w, walk.d_u, walk.d_w, walk.step, edges.p, edges.u, edges.w,
            edges.d_u, edges.d_w, closed, planes.x, planes.y, planes.z, np.ascontiguousarray(centres), e1, e2)
        theta = np.arctan2(plane_y, plane_x)
        has_seed = np.zeros(n, dtype=bool)
        has_seed[edges.p] = True
        endpoints, swept, perimeter = winding_kernels.angles_kernel(theta, plane_x, plane_y, ptr, closed, has_seed)
    else:
        crossings = _path_order(walk, edges, closed, n)
        along = _plane_coordinates(crossings, planes, centres, axes)
        theta, path, cross_u, cross_w, plane_x, plane_y = _in_path_order(crossings, closed, along)
        endpoints, swept, perimeter = _winding_angles(theta, plane_x, plane_y, crossings.ptr, crossings.length,
                                                      edges.p, closed)
        ptr = crossings.ptr
    paper = _vertex_endpoint_winding(vertices, centres, axes, ptr, path, frames if compiled else None, compiled)
    return WindingPaths(endpoints=endpoints, swept=swept, paper=paper, closed=closed, perimeter=perimeter,
                        ptr=ptr, vertex=path, edge_u=cross_u, edge_w=cross_w, plane_x=plane_x, plane_y=plane_y)


def _seed_edges(seed: np.ndarray, faces: np.ndarray, planes: _Planes) -> _SeedEdges:
    """The exit and entry edges of every seed face.

    seed : (n,) int64, seed face per centre (-1: none); faces : (m, 3) int64.
    Returns a :class:`_SeedEdges`.
    """
    p = np.nonzero(seed >= 0)[0]
    corner = faces[seed[p]]
    d = planes(np.repeat(p, 3), corner.ravel()).reshape(-1, 3)
    positive = d >= 0
    after = np.roll(positive, -1, axis=1)
    rows = np.arange(len(p))
    exit_k = np.argmax(positive & ~after, axis=1)    # + to -: where the seed's link starts
    entry_k = np.argmax(~positive & after, axis=1)   # - to +: where it ends
    k = np.concatenate([exit_k, entry_k])
    both = np.concatenate([rows, rows])
    u, w = corner[both, k], corner[both, (k + 1) % 3]
    d_u, d_w = d[both, k], d[both, (k + 1) % 3]
    return _SeedEdges(p=p, who=p[both], k=k, u=u, w=w, d_u=d_u, d_w=d_w)


def walk_chains_numpy(seed, edges: _SeedEdges, faces, twins, slots, balls, planes) -> tuple[_Walk, np.ndarray]:
    """Walk both ways from every seed face, one face per numpy step, until each chain ends
    or its two walkers meet (the numpy reference of :func:`walk_chains`).

    seed : (n,) int64 ; edges : the seeds' :class:`_SeedEdges` ; faces, twins, slots :
    (m, 3) int64 (:func:`face_twins`). Returns the crossed edges (a :class:`_Walk`) and
    closed (n,) bool, P_r(p) is a closed loop.
    """
    n = len(seed)
    p, who = edges.p, edges.who
    forward = np.repeat([0, 1], len(p))
    row, col, shift = balls.membership_keys(who)
    state = np.stack([who, seed[who], edges.k, edges.u, edges.w, row, col, shift, forward], axis=1)
    heights = np.stack([edges.d_u, edges.d_w], axis=1)
    closed = np.zeros(n, dtype=bool)
    # The two walkers of a closed loop meet half way round: forward's next face is where
    # backward stands (or both want the same face, and backward yields).
    current = np.full((2, n), -1)
    current[:, p] = seed[p]
    wanted = np.full((2, n), -1)
    plane = planes.walker(who)
    twin_code = np.where(twins >= 0, twins * 3 + slots, -1).ravel()
    face_flat = faces.ravel()
    records, step = [], 0
    while len(state):
        who, direction = state[:, 0], state[:, 8]
        code = twin_code[state[:, 1] * 3 + state[:, 2]]
        nxt, j = code // 3, code % 3
        wanted[direction, who] = nxt
        meet = (nxt == current[1 - direction, who]) | ((direction == 0) & (nxt == wanted[1, who]))
        wanted[direction, who] = -1
        closed[who[meet & (code >= 0)]] = True
        third = face_flat[np.maximum(code - j + (j + 2) % 3, 0)]
        go = (code >= 0) & ~meet & balls.contains_keyed(state[:, 5], state[:, 6], state[:, 7], third)
        if not go.all():
            state, heights, plane, nxt, j, third = state[go], heights[go], plane[go], nxt[go], j[go], third[go]
            if not len(state):
                break
            who, direction = state[:, 0], state[:, 8]
        current[direction, who] = nxt
        d_t = planes.step(plane, third)
        # the face's next crossing edge is (u, third) when third is on w's side, else (third, w)
        same = (d_t >= 0) == (heights[:, 1] >= 0)
        state[:, 1] = nxt
        state[:, 2] = np.where(same, j + 1, j + 2) % 3
        state[:, 3] = np.where(same, state[:, 3], third)
        state[:, 4] = np.where(same, third, state[:, 4])
        heights = np.stack([np.where(same, heights[:, 0], d_t), np.where(same, d_t, heights[:, 1])], axis=1)
        records.append((state[:, [0, 8, 3, 4]], heights, step))
        step += 1
    return _walk_records(records), closed


def _walk_records(records: list) -> _Walk:
    """The walk's per-step records, (ints (k, 4) int64 [who, forward, u, w], heights (k, 2)
    float64, step int), concatenated into a :class:`_Walk`."""
    if records:
        ints = np.concatenate([r[0] for r in records])
        hts = np.concatenate([r[1] for r in records])
        steps = np.concatenate([np.full(len(r[0]), r[2]) for r in records])
    else:
        ints, hts, steps = np.zeros((0, 4), dtype=np.int64), np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    return _Walk(who=ints[:, 0], forward=ints[:, 1], u=ints[:, 2], w=ints[:, 3], d_u=hts[:, 0], d_w=hts[:, 1],
                 step=steps)


def _path_order(walk: _Walk, edges: _SeedEdges, closed: np.ndarray, n: int) -> _Crossings:
    """Every crossing with its row in path order: per centre the backward edges (last
    first), the seed's exit and entry edges, the forward edges; a closed loop starts at
    its seed's exit edge and ends with it again.

    closed : (n,) bool. Returns a :class:`_Crossings`.
    """
    r_who, r_forward = walk.who, walk.forward == 1
    n_back = np.bincount(r_who[~r_forward], minlength=n)
    length = n_back + np.bincount(r_who[r_forward], minlength=n)
    length[edges.p] += 2
    ptr = np.concatenate([[0], np.cumsum(length)])
    owner = np.concatenate([r_who, edges.who])
    edge_u, edge_w = np.concatenate([walk.u, edges.u]), np.concatenate([walk.w, edges.w])
    d_u, d_w = np.concatenate([walk.d_u, edges.d_u]), np.concatenate([walk.d_w, edges.d_w])
    place = np.concatenate([np.where(r_forward, n_back[r_who] + 2 + walk.step, n_back[r_who] - 1 - walk.step),
                            n_back[edges.who] + np.repeat([0, 1], len(edges.p))])
    # a closed loop's first and last edges are the edge where its walkers met; start it at
    # the seed's exit edge instead (rotate by n_back; the last place repeats the first)
    size = length[owner]
    rotate = closed[owner] & (place < size - 1)
    place[rotate] = (place[rotate] - n_back[owner[rotate]]) % (size[rotate] - 1)
    place += ptr[owner]
    return _Crossings(owner=owner, edge_u=edge_u, edge_w=edge_w, d_u=d_u, d_w=d_w, place=place, length=length,
                      ptr=ptr)


def _plane_coordinates(crossings: _Crossings, planes: _Planes, centres: np.ndarray,
                       axes: np.ndarray) -> list[np.ndarray]:
    """Crossing points x_u + t (x_w - x_u) in their centre's plane: [x, y], two (t,) float64
    arrays, coordinates along (e1, e2) of :func:`plane_frames`, origin Z."""
    d_u, d_w, owner = crossings.d_u, crossings.d_w, crossings.owner
    edge_u, edge_w = crossings.edge_u, crossings.edge_w
    gap = d_u - d_w
    t = np.clip(np.divide(d_u, gap, out=np.full_like(gap, 0.5), where=gap != 0), 0.0, 1.0)
    e1, e2 = plane_frames(axes)
    along = [np.zeros(len(owner)), np.zeros(len(owner))]
    for axis, x in enumerate((planes.x, planes.y, planes.z)):
        q = x[edge_u] + t * (x[edge_w] - x[edge_u]) - np.ascontiguousarray(centres[:, axis])[owner]
        along[0] += q * np.ascontiguousarray(e1[:, axis])[owner]
        along[1] += q * np.ascontiguousarray(e2[:, axis])[owner]
    return along


def _nearer_ends(crossings: _Crossings) -> np.ndarray:
    """Each crossed edge's end nearer to the plane (smaller |d|, lower index on a tie): the
    path vertex; (t,) int64."""
    abs_u, abs_w = np.abs(crossings.d_u), np.abs(crossings.d_w)
    edge_u, edge_w = crossings.edge_u, crossings.edge_w
    return np.where((abs_w < abs_u) | ((abs_w == abs_u) & (edge_w < edge_u)), edge_w, edge_u)


def _in_path_order(crossings: _Crossings, closed: np.ndarray, along: list[np.ndarray]) -> tuple[np.ndarray, ...]:
    """The crossings' polar angle theta, path vertex, crossed edge (u, w) and plane (x, y)
    in path order, a closed loop's last row a copy of its first: six (t,) arrays, float64
    theta, x, y and int64 vertex, u, w."""
    total = int(crossings.ptr[-1])
    place = crossings.place
    theta, path = np.empty(total), np.empty(total, dtype=np.int64)
    cross_u, cross_w = np.empty(total, dtype=np.int64), np.empty(total, dtype=np.int64)
    plane_x, plane_y = np.empty(total), np.empty(total)
    theta[place] = np.arctan2(along[1], along[0])
    path[place] = _nearer_ends(crossings)
    cross_u[place], cross_w[place] = crossings.edge_u, crossings.edge_w
    plane_x[place], plane_y[place] = along
    loops = np.nonzero(closed)[0]
    last, first = crossings.ptr[loops + 1] - 1, crossings.ptr[loops]
    theta[last], path[last], cross_u[last], cross_w[last], plane_x[last], plane_y[last] = (
        theta[first], path[first], cross_u[first], cross_w[first], plane_x[first], plane_y[first])
    return theta, path, cross_u, cross_w, plane_x, plane_y


def _winding_angles(theta, plane_x, plane_y, ptr: np.ndarray, length: np.ndarray, p: np.ndarray,
                    closed: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``endpoints`` and ``swept`` winding angles and the perimeter of every path.

    theta, plane_x, plane_y : (t,) float64 in path order ; ptr (n + 1,), length (n,) int64:
    each path's rows ; p : (s,) int64, the centres with a seed ; closed : (n,) bool.
    Returns three (n,) float64 arrays.
    """
    n = len(closed)
    # swept: the turns between consecutive crossing points of each path
    owner = np.repeat(np.arange(n), length)
    link = np.nonzero(owner[1:] == owner[:-1])[0]
    sweep = np.bincount(owner[link], weights=_wrap(theta[link + 1] - theta[link]), minlength=n)
    swept = np.minimum(np.abs(sweep), TWO_PI)
    perimeter = np.bincount(owner[link], weights=np.hypot(plane_x[link + 1] - plane_x[link],
                                                          plane_y[link + 1] - plane_y[link]), minlength=n)
    endpoints = np.full(n, np.pi)
    is_open = p[~closed[p]]
    endpoints[is_open] = _endpoint_winding(theta[ptr[is_open]], theta[ptr[is_open + 1] - 1])
    endpoints[closed] = TWO_PI
    return endpoints, swept, perimeter


def _endpoint_winding(first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """2 pi - the unsigned angle between polar angles ``first`` and ``last`` (k,) float64;
    (k,) float64 in [pi, 2 pi]."""
    return TWO_PI - np.abs(_wrap(last - first))


def _polar_angle(vectors: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """Polar angle of (k, 3) vectors projected on the planes of frames e1, e2 (k, 3); (k,) float64."""
    return np.arctan2(np.einsum("ij,ij->i", vectors, e2), np.einsum("ij,ij->i", vectors, e1))


def _vertex_endpoint_winding(vertices, centres, axes, ptr, path, frames=None, compiled: bool = False) -> np.ndarray:
    """The paper-literal W: 2 pi - the angle at Z between the projected first and last
    distinct *vertices* of the edge path (closed or not); pi with fewer than two.
    (n,) float64. ``frames``: :func:`plane_frames` of ``axes``, if already known;
    ``compiled``: find each path's first and last distinct vertex in a compiled loop."""
    n = len(centres)
    if compiled:
        first_vertex, last_index = winding_kernels.distinct_ends_kernel(ptr, path)
    else:
        first_vertex, last_index = _distinct_ends(ptr, path, n)
    ok = last_index >= 0
    out = np.full(n, np.pi)
    if ok.any():
        e1, e2 = plane_frames(axes[ok]) if frames is None else (frames[0][ok], frames[1][ok])
        angle_a = _polar_angle(vertices[first_vertex[ok]] - centres[ok], e1, e2)
        angle_b = _polar_angle(vertices[path[last_index[ok]]] - centres[ok], e1, e2)
        out[ok] = _endpoint_winding(angle_a, angle_b)
    return out


def _distinct_ends(ptr: np.ndarray, path: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Each path's first vertex (-1 for an empty path) and the row of its last entry that
    differs from it (-1 if none: a closed path ends on its first vertex, and consecutive
    entries may repeat); two (n,) int64."""
    owner = np.repeat(np.arange(n), np.diff(ptr))
    first_vertex = np.full(n, -1, dtype=np.int64)
    has = np.diff(ptr) > 0
    first_vertex[has] = path[ptr[:-1][has]]
    position = np.where(path != first_vertex[owner], np.arange(len(path)), -1)
    last_index = np.full(n, -1, dtype=np.int64)
    if has.any():
        last_index[has] = np.maximum.reduceat(position, ptr[:-1][has])
    return first_vertex, last_index
