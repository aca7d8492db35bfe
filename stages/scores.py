"""scores: sphere (S^2) and circle (S^1) caging scores of every geodesic ball (paper Sec. III, IV-B/C).

Pure core: :func:`score_mesh` takes arrays and returns a :class:`ScoreResult`; it reads
and writes no file. Coordinates are in object units (the pipeline normalises each object
to bounding-sphere radius R_b = 1, so the ball radius is r = pi / s); angles in radians.

Definitions (each one is what the code computes, exactly)
---------------------------------------------------------
Faces.  A face repeating a vertex index is dropped (degenerate); a face with the same
three vertices as an earlier face, in any order or orientation, is dropped (duplicate).
Faces are assumed consistently oriented (``ScoreResult.inconsistent_edges`` counts the
edges where they are not); normals point outward after the check below.

K(v), discrete total Gauss curvature (angle defect).  ``2 pi - sum of the face angles at
v`` for an interior vertex; ``pi - sum`` for a vertex on a boundary edge (an edge of exactly
one face; an edge of three or more faces is not one), the geodesic-curvature convention
under which sum_v K(v) = 2 pi chi holds for surfaces with boundary too; 0 for a vertex in
no face. Angles are atan2(|a x b|, a . b), so
a zero-length edge gives angle 0, never NaN.

G_r(p), the geodesic ball.  Vertex set ``{q : dist(p, q) <= r (1 + 1e-12)}`` with ``dist`` one of
``hops`` (shortest edge path's edge count times the mean edge length, the paper's
choice), ``edges`` (shortest edge-path length) or ``heat`` (heat-method geodesic distance,
potpourri3d, per connected component; a non-finite solver value counts as unreachable). Its submesh is the set of faces whose three vertices are in the ball. A ball
never leaves the connected component of p; a vertex in no face is alone in its ball.

S_r(p) = sum of K(v) over the vertices of G_r(p).

Z_r(p), A_r(p).  Centre of mass (mean position) of the ball's vertices, and the unit
eigenvector of their covariance (population, 1/n) with the largest eigenvalue, signed so
that its largest-magnitude coordinate is positive (for a one-vertex ball: (0, 0, 1)).

Concave centre.  p is concave when ``(x_p - mean of its 1-ring neighbours) . n_p <
-1e-9 * mean edge length``, n_p being the area-weighted vertex normal, outward: face order
gives the normal, and for a closed component with negative signed volume it is flipped.
Flat and saddle-flat centres (the umbrella vector in the tangent plane) are not concave.
Concave centres are left out of :meth:`ScoreResult.best_sphere`.

P_r(p), the winding path.  Let ``d(v) = (x_v - Z) . A`` and call v positive when d(v) >= 0.
A *crossing face* is a submesh face whose vertices are not all on one side. It meets the
plane Pi (through Z, normal A) in one segment, a *link*, from the crossing point on its
edge that goes positive -> negative in the face's vertex order to the crossing point on
its edge that goes negative -> positive; edge (u, w) crosses at x_u + t (x_w - x_u),
t = d(u) / (d(u) - d(w)). The link of the face across a link's second edge follows it, so
links chain into the pieces of the polygon Pi ∩ G_r(p), open paths or closed loops; a
chain ends where the next face is not in the submesh, and at boundary, non-manifold and
inconsistently oriented edges.
P_r(p) is the chain through a *seed* face: from q = p, while no crossing face has q as a
vertex, step to q's ball neighbour of smallest |d| (lowest index on a tie) if its |d| is
smaller than |d(q)|; the seed is the lowest-index crossing face at the vertex reached or,
if the descent stalls at a local minimum of |d| (seen only with balls covering most of a
mesh), the crossing face whose centroid is nearest to x_p. The chain is followed from the
seed forward and backward until it ends or comes back to the seed (a closed loop).
As an edge path (:meth:`ScoreResult.path`) P_r(p) is, for each crossing edge in chain
order, its end nearer to Pi (smaller |d|, lower index on a tie), repeats dropped;
consecutive vertices are joined by a mesh edge, and a closed path ends where it began.

W_r(p), the winding angle.  ``endpoints`` (the paper's formula): 2 pi if P_r(p) is a closed
loop, else ``2 pi - Angle_Z(a, b)``, a and b the first and last crossing points of the path
projected on Pi and Angle their unsigned angle at Z in [0, pi]; W is in [pi, 2 pi].
``swept`` (the quantity the paper approximates): |sum over the links of the signed angle
each subtends at Z about A|, capped at 2 pi, i.e. the unwrapped polar-angle sweep of the
projected path; in [0, 2 pi], 2 pi for a loop around the axis, 0 for one that is not.
It is ill-defined when the path runs through Z, as on an exactly flat ball, where Z lies
on the surface: the polar angle jumps there; the endpoint formula gives pi as it should.
A ball with no link (a single vertex, or no face crossing Pi) gets W = pi (endpoints)
and 0 (swept).

Ranking.  best_sphere: vertices by S descending among non-concave centres; best_circle:
all vertices by W descending. Scores are compared rounded to multiples of SCORE_TIE_TOL
(1e-9), so rounding noise does not break ties; tied vertices come in increasing index order.

Speed: the balls are bit-packed (geocage/geodesic.py); the moments are one membership
product per cluster of centres; seeds and chains are walked for all centres at once, one
face per numpy step. Nothing loops over vertices in Python.
"""

from __future__ import annotations

from numbers import Integral, Real

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from geocage.geodesic import (
    DIST_RTOL, WORD_BITS, BallSets, distance_balls, edge_distances, heat_distances, hop_balls,
    mesh_graph,
)

# The stage's cache key covers these besides this file (geocage/cache.py).
SOURCES = ("geocage/geodesic.py", "geocage/meshio.py", "geocage/recording.py")
LIBRARIES = ("numpy", "scipy", "potpourri3d")

GEODESICS = ("hops", "edges", "heat")
WINDINGS = ("endpoints", "swept")
CONCAVE_TOL = 1e-9     # concavity threshold on the umbrella . normal, times the mean edge length
SCORE_TIE_TOL = 1e-9   # scores this close are tied in the rankings (then ordered by index)
TWO_PI = 2.0 * np.pi


# ----------------------------------------------------------------------------- inputs

def check_inputs(vertices, faces, radius, geodesic, winding) -> tuple[np.ndarray, np.ndarray, float]:
    """Validate the arguments of :func:`score_mesh`; returns float64 vertices, int64 faces, radius."""
    v = np.asarray(vertices)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError(f"vertices must be (n, 3) float with n >= 1, got shape {v.shape}")
    if v.dtype == bool or not (np.issubdtype(v.dtype, np.floating) or np.issubdtype(v.dtype, np.integer)):
        raise ValueError(f"vertices must be (n, 3) float, got dtype {v.dtype}")
    v = v.astype(np.float64)
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        rows = np.nonzero(bad)[0]
        raise ValueError(f"vertices must be finite, got NaN or inf in {len(rows)} rows, first row {rows[0]}: "
                         f"{v[rows[0]].tolist()}")
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError(f"faces must be (m, 3) int with m >= 1, got shape {f.shape}")
    if f.dtype == bool or not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"faces must be (m, 3) int, got dtype {f.dtype}")
    f = f.astype(np.int64)
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"faces must index vertices 0..{len(v) - 1}, got indices from {f.min()} to {f.max()}")
    if isinstance(radius, (bool, np.bool_)) or not isinstance(radius, Real):
        raise ValueError(f"radius must be a real number > 0, got {radius!r}")
    if not np.isfinite(radius) or radius <= 0:
        raise ValueError(f"radius must be finite and > 0, got {radius!r}")
    if geodesic not in GEODESICS:
        raise ValueError(f"geodesic must be one of {GEODESICS}, got {geodesic!r}")
    if winding not in WINDINGS:
        raise ValueError(f"winding must be one of {WINDINGS}, got {winding!r}")
    return v, f, float(radius)


def clean_faces(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Drop degenerate faces (a repeated index) and later duplicates of a vertex triple.

    faces : (m, 3) int64. Returns kept faces (k, 3), their input indices (k,), and the
    numbers of degenerate and duplicate faces dropped.
    """
    proper = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    index = np.nonzero(proper)[0]
    triples = np.sort(faces[index], axis=1)
    base = int(faces.max()) + 1
    if base ** 3 < 2**63:
        _, first = np.unique((triples[:, 0] * base + triples[:, 1]) * base + triples[:, 2], return_index=True)
    else:
        _, first = np.unique(triples, axis=0, return_index=True)
    keep = index[np.sort(first)]
    return faces[keep], keep, int(len(faces) - len(index)), int(len(index) - len(keep))


# ----------------------------------------------------------------------------- per-vertex geometry

def corner_angles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Angle of each face at each of its corners; (m, 3) float64, atan2 form (never NaN)."""
    p = vertices[faces]
    a = np.roll(p, -1, axis=1) - p
    b = np.roll(p, -2, axis=1) - p
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=2), np.einsum("fki,fki->fk", a, b))


def edge_face_counts(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges (e, 2) and the number of faces on each, (e,)."""
    pairs = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    keys, counts = np.unique(pairs[:, 0] * n_vertices + pairs[:, 1], return_counts=True)
    return np.stack([keys // n_vertices, keys % n_vertices], axis=1), counts


def gauss_curvature(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Discrete total Gauss curvature K(v) (angle defect) and the boundary-vertex flags.

    vertices : (n, 3) float64 ; faces : (m, 3) int64, no degenerate faces.
    Returns K (n,) float64 and boundary (n,) bool; see the module doc for the conventions.
    """
    n = len(vertices)
    angle_sum = np.bincount(faces.ravel(), weights=corner_angles(vertices, faces).ravel(), minlength=n)
    in_face = np.bincount(faces.ravel(), minlength=n) > 0
    edges, counts = edge_face_counts(faces, n)
    boundary = np.zeros(n, dtype=bool)
    boundary[edges[counts == 1].ravel()] = True
    full_angle = np.where(boundary, np.pi, TWO_PI)
    return np.where(in_face, full_angle - angle_sum, 0.0), boundary


def outward_normals(vertices: np.ndarray, faces: np.ndarray, boundary: np.ndarray) -> np.ndarray:
    """Unit area-weighted vertex normals, flipped on closed components of negative volume.

    Returns (n, 3) float64; zero rows for vertices in no face.
    """
    n = len(vertices)
    p = vertices[faces]
    face_normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    normal = np.zeros((n, 3))
    for axis in range(3):
        normal[:, axis] = np.bincount(faces.ravel(), weights=np.repeat(face_normal[:, axis], 3), minlength=n)
    rows = np.concatenate([faces[:, 0], faces[:, 0]])
    cols = np.concatenate([faces[:, 1], faces[:, 2]])
    n_comp, label = connected_components(csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)),
                                         directed=False)
    volume = np.bincount(label[faces[:, 0]], weights=np.einsum("fi,fi->f", p[:, 0], np.cross(p[:, 1], p[:, 2])),
                         minlength=n_comp)
    open_comp = np.bincount(label, weights=boundary, minlength=n_comp) > 0
    flip = (volume < 0) & ~open_comp
    normal[flip[label]] *= -1.0
    length = np.linalg.norm(normal, axis=1)
    return np.divide(normal, length[:, None], out=np.zeros_like(normal), where=length[:, None] > 0)


def concave_centres(vertices: np.ndarray, edges: np.ndarray, normals: np.ndarray, scale: float) -> np.ndarray:
    """Concave 1-ring test of the module doc; (n,) bool."""
    n = len(vertices)
    rows = np.concatenate([edges[:, 0], edges[:, 1]])
    cols = np.concatenate([edges[:, 1], edges[:, 0]])
    adjacency = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    ring_mean = (adjacency @ vertices) / np.maximum(degree, 1)[:, None]
    height = np.einsum("ij,ij->i", vertices - ring_mean, normals)
    return (degree > 0) & (height < -CONCAVE_TOL * scale)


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
    unique, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    order = np.argsort(key, kind="stable")
    reverse = end * n_vertices + start
    pos = np.minimum(np.searchsorted(unique, reverse), len(unique) - 1)
    ok = (unique[pos] == reverse) & (counts[pos] == 1) & (counts[inverse] == 1)
    half = np.full(len(key), -1, dtype=np.int64)
    half[ok] = order[np.searchsorted(key[order], reverse[ok])]
    twin = np.where(half >= 0, half // 3, -1).reshape(-1, 3)
    slot = np.where(half >= 0, half % 3, -1).reshape(-1, 3)
    return twin, slot


# ----------------------------------------------------------------------------- balls

_BYTE_BITS = np.unpackbits(np.arange(256, dtype=np.uint8)[:, None], axis=1, bitorder="little").astype(np.float64)
# Region rows per membership product: small enough for the (rows x centres) float block to
# stay in cache and for OpenBLAS to stay single-threaded (it threads above m * n * k =
# 2**18, and threads thrash when the pipeline's other processes hold the cores).
_GEMM_SIZE = 2**18


def ball_moments(balls: BallSets, vertices: np.ndarray, curvature: np.ndarray):
    """Size, S_r, centre of mass and covariance of every ball.

    Returns sizes (n,) int64, sphere_score (n,), centres (n, 3), covariances (n, 3, 3).
    Per cluster, (features x region) @ (region x centres) membership products, the 0/1
    membership expanded from the packed words by a byte lookup, a cache-sized block of
    rows at a time.
    """
    n = len(vertices)
    width = balls.n_words * WORD_BITS
    sums = np.zeros((n, 11))
    for cluster in range(balls.n_clusters):
        part = balls.region(cluster)
        region = balls.vertex[part]
        centres = balls.sources[cluster]
        valid = centres >= 0
        shift = vertices[region].mean(axis=0)
        y = vertices[region] - shift
        features = np.column_stack([np.ones(len(region)), curvature[region], y,
                                    y[:, 0] * y[:, 0], y[:, 0] * y[:, 1], y[:, 0] * y[:, 2],
                                    y[:, 1] * y[:, 1], y[:, 1] * y[:, 2], y[:, 2] * y[:, 2]])
        packed = balls.words[part].view(np.uint8).reshape(len(region), -1)
        block = np.zeros((11, width))
        rows = max(8, _GEMM_SIZE // (11 * width))
        for row in range(0, len(region), rows):
            member = np.take(_BYTE_BITS, packed[row:row + rows], axis=0).reshape(-1, width)
            block += features[row:row + rows].T @ member
        block = block[:, valid].T
        count = block[:, :1]
        mean = block[:, 2:5] / count
        sums[centres[valid], 0:2] = block[:, 0:2]
        sums[centres[valid], 2:5] = mean + shift
        sums[centres[valid], 5:] = block[:, 5:] / count - _outer6(mean)
    sizes = np.rint(sums[:, 0]).astype(np.int64)
    centres = sums[:, 2:5].copy()
    xx, xy, xz, yy, yz, zz = sums[:, 5:].T
    covariances = np.stack([np.stack([xx, xy, xz], -1), np.stack([xy, yy, yz], -1),
                            np.stack([xz, yz, zz], -1)], axis=1)
    return sizes, sums[:, 1].copy(), centres, covariances


def _outer6(mean: np.ndarray) -> np.ndarray:
    x, y, z = mean.T
    return np.stack([x * x, x * y, x * z, y * y, y * z, z * z], axis=1)


def principal_axes(covariances: np.ndarray) -> np.ndarray:
    """Unit eigenvector of the largest eigenvalue, largest-magnitude coordinate positive; (n, 3)."""
    _, vectors = np.linalg.eigh(covariances)
    axes = vectors[:, :, 2]
    pivot = np.argmax(np.abs(axes), axis=1)
    sign = np.sign(axes[np.arange(len(axes)), pivot])
    return axes * np.where(sign == 0, 1.0, sign)[:, None]


# ----------------------------------------------------------------------------- winding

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


def _plane_frames(axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal (e1, e2) spanning each plane, e1 x e2 = A; two (n, 3) arrays."""
    reference = np.eye(3)[np.argmin(np.abs(axes), axis=1)]
    e1 = np.cross(axes, reference)
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    return e1, np.cross(axes, e1)


def _wrap(angle: np.ndarray) -> np.ndarray:
    """A difference of two polar angles (in (-2 pi, 2 pi)) brought to [-pi, pi)."""
    return np.where(angle >= np.pi, angle - TWO_PI, np.where(angle < -np.pi, angle + TWO_PI, angle))


def _ranges(start: np.ndarray, count: np.ndarray) -> np.ndarray:
    """Concatenation of arange(start[i], start[i] + count[i])."""
    offset = np.cumsum(count) - count
    return np.repeat(start - offset, count) + np.arange(int(count.sum()))


class _VertexFaces:
    """Faces around each vertex (CSR)."""

    def __init__(self, faces: np.ndarray, n: int):
        order = np.argsort(faces.ravel(), kind="stable")
        self.face = order // 3
        self.first = np.searchsorted(faces.ravel()[order], np.arange(n + 1))

    def pairs(self, centre: np.ndarray, vertex: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        count = self.first[vertex + 1] - self.first[vertex]
        return np.repeat(centre, count), self.face[_ranges(self.first[vertex], count)]


def _crossing_faces_at(centre, vertex, faces, around, balls, planes):
    """Lowest-index crossing face (submesh face with vertices on both sides of the
    plane) at each (centre, vertex) pair; (k,) int64, len(faces) where there is none."""
    pair, face = around.pairs(np.arange(len(centre)), vertex)
    who = np.repeat(centre[pair], 3)
    corner = faces[face].ravel()
    inside = balls.contains_pairs(who, corner).reshape(-1, 3).all(axis=1)
    positive = (planes(who, corner) >= 0).reshape(-1, 3)
    crossing = inside & positive.any(axis=1) & ~positive.all(axis=1)
    best = np.full(len(centre), len(faces))
    np.minimum.at(best, pair[crossing], face[crossing])
    return best


def seed_faces(balls, faces, neighbours, vertices, planes) -> np.ndarray:
    """Seed face of every centre's winding path; (n,) int64, -1 when the ball has none.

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


def _nearest_crossing_faces(centre, faces, balls, vertices, planes):
    """Crossing face whose centroid is nearest to x_p, for each centre p; (k,) int64, -1
    when the ball has none.

    A crossing face's heights span an interval of at most its longest edge around 0, so
    only faces whose centroid is that close to the plane are tested.
    """
    m = len(faces)
    corner = vertices[faces]
    centroid = corner.mean(axis=1)
    reach = np.linalg.norm(corner - np.roll(corner, 1, axis=1), axis=2).max(axis=1)[:, None] * (1 + 1e-9)
    seed = np.full(len(centre), -1, dtype=np.int64)
    chunk = max(1, 2**21 // m)
    for start in range(0, len(centre), chunk):
        p = centre[start:start + chunk]
        near = np.multiply.outer(centroid[:, 0], planes.ax[p])
        near += np.multiply.outer(centroid[:, 1], planes.ay[p])
        near += np.multiply.outer(centroid[:, 2], planes.az[p])
        near -= planes.offset[p]
        face, j = np.nonzero(np.abs(near, out=near) <= reach)
        who = np.repeat(p[j], 3)
        inside = balls.contains_pairs(who, faces[face].ravel()).reshape(-1, 3).all(axis=1)
        positive = (planes(who, faces[face].ravel()) >= 0).reshape(-1, 3)
        crossing = inside & positive.any(axis=1) & ~positive.all(axis=1)
        face, j = face[crossing], j[crossing]
        gap = ((centroid[face] - vertices[p[j]]) ** 2).sum(axis=1)
        order = np.lexsort((face, gap, j))
        first = order[np.concatenate([[True], j[order][1:] != j[order][:-1]])] if len(order) else order
        seed[start + j[first]] = face[first]
    return seed


def winding_paths(vertices, faces, twins, slots, balls, neighbours, centres, axes):
    """Walk every centre's winding path from its seed face along the plane, both ways.

    All walkers (two per centre: forward across entry edges, backward across exit edges)
    advance one face per numpy step; a step only decides the next crossing edge, and the
    crossing points, turns and path vertices are computed afterwards in one pass.
    Returns W endpoints (n,), W swept (n,), closed (n,) bool, and the edge paths as
    (ptr (n + 1,), vertex (t,)) in path order, consecutive repeats included.
    """
    n = len(vertices)
    planes = _Planes(vertices, centres, axes)
    seed = seed_faces(balls, faces, neighbours, vertices, planes)
    p = np.nonzero(seed >= 0)[0]
    corner = faces[seed[p]]
    d = planes(np.repeat(p, 3), corner.ravel()).reshape(-1, 3)
    positive = d >= 0
    after = np.roll(positive, -1, axis=1)
    rows = np.arange(len(p))
    exit_k = np.argmax(positive & ~after, axis=1)    # + to -: where the seed's link starts
    entry_k = np.argmax(~positive & after, axis=1)   # - to +: where it ends
    # the seed's two crossing edges, then one walker per centre and direction (1 = forward)
    k = np.concatenate([exit_k, entry_k])
    both = np.concatenate([rows, rows])
    u, w = corner[both, k], corner[both, (k + 1) % 3]
    d_u, d_w = d[both, k], d[both, (k + 1) % 3]
    who = p[both]
    forward = np.repeat([0, 1], len(p))
    seed_edges = (who, u, w, d_u, d_w)
    row, col, shift = balls.membership_keys(who)
    state = np.stack([who, seed[who], k, u, w, row, col, shift, forward], axis=1)
    heights = np.stack([d_u, d_w], axis=1)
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

    # path order per centre: backward edges (last first), the seed's exit and entry edges, forward edges
    if records:
        ints = np.concatenate([r[0] for r in records])
        hts = np.concatenate([r[1] for r in records])
        steps = np.concatenate([np.full(len(r[0]), r[2]) for r in records])
    else:
        ints, hts, steps = np.zeros((0, 4), dtype=np.int64), np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    r_who, r_forward = ints[:, 0], ints[:, 1] == 1
    n_back = np.bincount(r_who[~r_forward], minlength=n)
    length = n_back + np.bincount(r_who[r_forward], minlength=n)
    length[p] += 2
    ptr = np.concatenate([[0], np.cumsum(length)])
    s_who, s_u, s_w, s_du, s_dw = seed_edges
    owner = np.concatenate([r_who, s_who])
    edge_u, edge_w = np.concatenate([ints[:, 2], s_u]), np.concatenate([ints[:, 3], s_w])
    d_u, d_w = np.concatenate([hts[:, 0], s_du]), np.concatenate([hts[:, 1], s_dw])
    place = np.concatenate([np.where(r_forward, n_back[r_who] + 2 + steps, n_back[r_who] - 1 - steps),
                            n_back[s_who] + np.repeat([0, 1], len(p))])
    # a closed loop's first and last edges are the edge where its walkers met; start it at
    # the seed's exit edge instead (rotate by n_back; the last place repeats the first)
    size = length[owner]
    rotate = closed[owner] & (place < size - 1)
    place[rotate] = (place[rotate] - n_back[owner[rotate]]) % (size[rotate] - 1)
    place += ptr[owner]

    # crossing point x_u + t (x_w - x_u): polar angle in its plane, and the edge's end
    # nearer to the plane (the path vertex)
    gap = d_u - d_w
    t = np.clip(np.divide(d_u, gap, out=np.full_like(gap, 0.5), where=gap != 0), 0.0, 1.0)
    e1, e2 = _plane_frames(axes)
    along = [np.zeros(len(owner)), np.zeros(len(owner))]
    for axis, x in enumerate((planes.x, planes.y, planes.z)):
        q = x[edge_u] + t * (x[edge_w] - x[edge_u]) - np.ascontiguousarray(centres[:, axis])[owner]
        along[0] += q * np.ascontiguousarray(e1[:, axis])[owner]
        along[1] += q * np.ascontiguousarray(e2[:, axis])[owner]
    abs_u, abs_w = np.abs(d_u), np.abs(d_w)
    total = int(ptr[-1])
    theta, path = np.empty(total), np.empty(total, dtype=np.int64)
    theta[place] = np.arctan2(along[1], along[0])
    path[place] = np.where((abs_w < abs_u) | ((abs_w == abs_u) & (edge_w < edge_u)), edge_w, edge_u)
    loops = np.nonzero(closed)[0]
    theta[ptr[loops + 1] - 1], path[ptr[loops + 1] - 1] = theta[ptr[loops]], path[ptr[loops]]

    # swept: the turns between consecutive crossing points of each path
    owner = np.repeat(np.arange(n), length)
    link = np.nonzero(owner[1:] == owner[:-1])[0]
    sweep = np.bincount(owner[link], weights=_wrap(theta[link + 1] - theta[link]), minlength=n)
    swept = np.minimum(np.abs(sweep), TWO_PI)
    endpoints = np.full(n, np.pi)
    is_open = p[~closed[p]]
    endpoints[is_open] = TWO_PI - np.abs(_wrap(theta[ptr[is_open + 1] - 1] - theta[ptr[is_open]]))
    endpoints[closed] = TWO_PI
    return endpoints, swept, closed, ptr, path


# ----------------------------------------------------------------------------- result

class ScoreResult:
    """Scores of every vertex's geodesic ball on one mesh, with the balls kept for queries.

    Attributes
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64
        The faces used (degenerate and duplicate faces dropped); ``face_index`` (m,) maps
        them to rows of the input faces.
    radius : float
    geodesic, winding_method : str
    mean_edge_length : float
    gauss_curvature : (n,) float64
    boundary : (n,) bool
    normals : (n, 3) float64, outward unit vertex normals.
    ball_sizes : (n,) int64, |G_r(p)|.
    sphere_score : (n,) float64, S_r(p).
    centres, axes : (n, 3) float64, Z_r(p) and A_r(p).
    winding : (n,) float64, W_r(p) of ``winding_method``; ``winding_endpoints`` and
        ``winding_swept`` hold both variants.
    concave : (n,) bool
    max_hops : int or None, the hop limit floor(r (1 + 1e-12) / mean edge length) ("hops" only).
    inconsistent_edges : int, edges of two faces that run the same way in both (faces
        not consistently oriented there: winding paths are cut at them).
    dropped_faces : dict, counts of ``degenerate`` and ``duplicate`` faces dropped.
    """

    def __init__(self, **fields):
        self._balls = fields.pop("balls")
        self._paths = fields.pop("paths")
        self.__dict__.update(fields)
        self._sphere_rank = _rank(self.sphere_score, ~self.concave)
        self._circle_rank = _rank(self.winding, np.ones(len(self.winding), dtype=bool))

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    def _vertex(self, p) -> int:
        if isinstance(p, (bool, np.bool_)) or not isinstance(p, Integral) or not 0 <= p < self.n_vertices:
            raise ValueError(f"p must be a vertex index in 0..{self.n_vertices - 1}, got {p!r}")
        return int(p)

    def ball(self, p: int) -> np.ndarray:
        """Sorted vertex indices of G_r(p); (k,) int64, always containing p."""
        return self._balls.members(self._vertex(p))

    def ball_faces(self, p: int) -> np.ndarray:
        """Submesh of G_r(p): sorted indices (into the input faces) of faces with all three vertices in the ball."""
        inside = np.zeros(self.n_vertices, dtype=bool)
        inside[self.ball(p)] = True
        return self.face_index[inside[self.faces].all(axis=1)]

    def path(self, p: int) -> np.ndarray:
        """P_r(p) as an edge path: ordered vertex indices, (k,) int64 (see module doc).

        Consecutive entries are joined by a mesh edge; a closed path ends with its first
        vertex; empty when the ball has no link.
        """
        p = self._vertex(p)
        ptr, vertex = self._paths["ptr"], self._paths["vertex"]
        sequence = vertex[ptr[p]:ptr[p + 1]]
        if len(sequence) == 0:
            return sequence.copy()
        return sequence[np.concatenate([[True], sequence[1:] != sequence[:-1]])]

    def path_closed(self, p: int) -> bool:
        """Whether P_r(p) is a closed loop."""
        return bool(self._paths["closed"][self._vertex(p)])

    def axis(self, p: int) -> np.ndarray:
        """A_r(p), (3,) unit vector."""
        return self.axes[self._vertex(p)].copy()

    def centre(self, p: int) -> np.ndarray:
        """Z_r(p), (3,)."""
        return self.centres[self._vertex(p)].copy()

    def best_sphere(self, n: int | None = None) -> np.ndarray:
        """Non-concave vertices by S_r descending (ties: lower index first); the first n, or all."""
        return _head(self._sphere_rank, n)

    def best_circle(self, n: int | None = None) -> np.ndarray:
        """All vertices by W_r descending (ties: lower index first); the first n, or all."""
        return _head(self._circle_rank, n)

    def summary(self) -> dict:
        """Sizes and score ranges, plain Python types, for a stage's log or meta.json."""
        sizes = self.ball_sizes
        return {
            "vertices": self.n_vertices, "faces": len(self.faces), "dropped_faces": dict(self.dropped_faces),
            "radius": self.radius, "geodesic": self.geodesic, "winding": self.winding_method,
            "mean_edge_length": self.mean_edge_length, "max_hops": self.max_hops,
            "ball_size": {"min": int(sizes.min()), "median": float(np.median(sizes)), "max": int(sizes.max())},
            "sphere_score": {"min": float(self.sphere_score.min()), "max": float(self.sphere_score.max())},
            "winding_angle": {"min": float(self.winding.min()), "max": float(self.winding.max())},
            "closed_paths": int(self._paths["closed"].sum()), "concave": int(self.concave.sum()),
            "boundary_vertices": int(self.boundary.sum()), "inconsistent_edges": self.inconsistent_edges,
        }


def _rank(score: np.ndarray, eligible: np.ndarray) -> np.ndarray:
    index = np.nonzero(eligible)[0]
    key = np.rint(score[index] / SCORE_TIE_TOL)
    return index[np.lexsort((index, -key))]


def _head(ranking: np.ndarray, n) -> np.ndarray:
    if n is None:
        return ranking.copy()
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, Integral) or n < 0:
        raise ValueError(f"n must be None or an int >= 0, got {n!r}")
    return ranking[: int(n)].copy()


# ----------------------------------------------------------------------------- entry point

def score_mesh(vertices, faces, radius, geodesic: str = "hops", winding: str = "endpoints") -> ScoreResult:
    """Sphere score S_r, winding angle W_r and concavity of the geodesic ball of every vertex.

    Parameters
    ----------
    vertices : (n, 3) float
        Positions in object units (bounding radius 1 in the pipeline); finite.
    faces : (m, 3) int
        Triangles, indices into ``vertices``. Degenerate and duplicate faces are dropped;
        several components are fine (balls stay in their component).
    radius : float > 0
        Ball radius r, same unit as ``vertices``.
    geodesic : {"hops", "edges", "heat"}
        Distance defining G_r(p); "hops" is the paper's.
    winding : {"endpoints", "swept"}
        Which winding angle ``ScoreResult.winding`` holds (both are computed).

    Returns
    -------
    ScoreResult

    Raises
    ------
    ValueError
        On malformed input; the message names the argument, what was expected and what came.

    See the module docstring for the exact definitions.
    """
    vertices, faces, radius = check_inputs(vertices, faces, radius, geodesic, winding)
    faces, face_index, n_degenerate, n_duplicate = clean_faces(faces)
    if len(faces) == 0:
        raise ValueError("faces must contain at least one triangle with three distinct vertices, got none")
    graph = mesh_graph(vertices, faces)
    mean_edge = graph.mean_edge_length
    if not mean_edge > 0:
        raise ValueError("faces must span a surface, got a mean edge length of 0 (all vertices coincide)")
    curvature, boundary = gauss_curvature(vertices, faces)
    normals = outward_normals(vertices, faces, boundary)
    concave = concave_centres(vertices, graph.edges, normals, mean_edge)
    max_hops = None
    if geodesic == "hops":
        max_hops = int(min(np.floor(radius / mean_edge * (1 + DIST_RTOL)), len(vertices)))
        balls = hop_balls(graph, vertices, max_hops)
    elif geodesic == "edges":
        balls = distance_balls(vertices, edge_distances(graph, radius), radius)
    else:
        balls = distance_balls(vertices, heat_distances(vertices, faces), radius)
    sizes, sphere, centres, covariances = ball_moments(balls, vertices, curvature)
    axes = principal_axes(covariances)
    twins, slots = face_twins(faces, len(vertices))
    _, edge_faces = edge_face_counts(faces, len(vertices))
    inconsistent = int((edge_faces == 2).sum() - (twins >= 0).sum() // 2)
    endpoints, swept, closed, path_ptr, path_vertex = winding_paths(
        vertices, faces, twins, slots, balls, graph.neighbours, centres, axes)
    paths = {"closed": closed, "ptr": path_ptr, "vertex": path_vertex}
    return ScoreResult(
        vertices=vertices, faces=faces, face_index=face_index, radius=radius, geodesic=geodesic,
        winding_method=winding, mean_edge_length=mean_edge, gauss_curvature=curvature, boundary=boundary,
        normals=normals, ball_sizes=sizes, sphere_score=sphere, centres=centres, axes=axes,
        winding=endpoints if winding == "endpoints" else swept, winding_endpoints=endpoints,
        winding_swept=swept, concave=concave, max_hops=max_hops, inconsistent_edges=inconsistent,
        dropped_faces={"degenerate": n_degenerate, "duplicate": n_duplicate}, balls=balls, paths=paths)


# --------------------------------------------------------------------------- runner
def best_centres(result: ScoreResult) -> tuple[int, int]:
    """The best S^2 centre (non-concave; every vertex if all are concave) and the best S^1 centre."""
    sphere = result.best_sphere(1)
    if len(sphere) == 0:
        sphere = _rank(result.sphere_score, np.ones(result.n_vertices, dtype=bool))[:1]
    return int(sphere[0]), int(result.best_circle(1)[0])


def run(ctx) -> dict:
    """Score the remeshed noisy mesh at scale s (radius r = pi / s) and keep the best balls."""
    import json

    from geocage import recording
    from geocage.meshio import read_ply

    vertices, faces = read_ply(ctx.inputs["mesh"] / "mesh.ply")
    radius = float(np.pi / ctx.params["scale"])
    result = score_mesh(vertices, faces, radius, geodesic=ctx.params["geodesic"], winding=ctx.params["winding"])
    top = ctx.params["top"]
    sphere_rank, circle_rank = result.best_sphere(top), result.best_circle(top)
    p_sphere, p_circle = best_centres(result)
    if len(sphere_rank) == 0:
        ctx.warn("every centre has a concave 1-ring; the S2 centre is the best of all vertices")
        sphere_rank = np.array([p_sphere])
    arrays = {
        "gauss_curvature": result.gauss_curvature, "sphere_score": result.sphere_score,
        "winding": result.winding, "winding_endpoints": result.winding_endpoints,
        "winding_swept": result.winding_swept, "concave": result.concave, "ball_sizes": result.ball_sizes,
        "normals": result.normals, "sphere_ranking": sphere_rank, "circle_ranking": circle_rank,
        "sphere_ball": result.ball(p_sphere), "circle_ball": result.ball(p_circle),
        "circle_path": result.path(p_circle), "circle_axis": result.axis(p_circle),
        "circle_centre": result.centre(p_circle), "sphere_axis": result.axis(p_sphere),
        "sphere_centre": result.centre(p_sphere),
    }
    with open(ctx.out / "scores.npz", "wb") as handle:
        np.savez(handle, **{k: np.asarray(v) for k, v in arrays.items()})

    base = ctx.entity
    recording.log_mesh(ctx.rec, f"{base}/sphere_score", vertices, faces,
                       colors=recording.scalar_colors(result.sphere_score))
    recording.log_mesh(ctx.rec, f"{base}/winding", vertices, faces,
                       colors=recording.scalar_colors(result.winding))
    for cage, ranking in (("S2", sphere_rank), ("S1", circle_rank)):
        for rank, p in enumerate(ranking):
            ball_faces = faces[result.ball_faces(int(p))]
            recording.log_mesh(ctx.rec, f"{base}/best_{cage}/{rank + 1}", vertices, ball_faces,
                               color=(220, 60, 60) if rank == 0 else (240, 170, 120))
    path = vertices[result.path(p_circle)]
    if result.path_closed(p_circle) and len(path):
        path = np.vstack([path, path[:1]])
    ctx.rec.log(f"{base}/best_S1/path", recording.rr.LineStrips3D([path.astype(np.float32)],
                                                               colors=[(40, 90, 230)], radii=0.006))
    total = float(result.gauss_curvature.sum())
    genus = json.loads((ctx.inputs["mesh"] / "meta.json").read_text())["summary"].get("genus")
    return {
        "radius": radius, "mean_edge_length": float(result.mean_edge_length),
        "vertices": int(len(vertices)),
        "best_sphere_vertex": p_sphere, "best_sphere_score": float(result.sphere_score[p_sphere]),
        "best_sphere_score_pi": float(result.sphere_score[p_sphere] / np.pi),
        "best_circle_vertex": p_circle, "best_winding": float(result.winding[p_circle]),
        "best_winding_pi": float(result.winding[p_circle] / np.pi),
        "total_curvature_pi": total / np.pi, "genus": genus, "concave_fraction": float(result.concave.mean()),
        "sphere_ball_size": int(len(arrays["sphere_ball"])), "circle_path_length": int(len(arrays["circle_path"])),
        "details": result.summary(),
    }
