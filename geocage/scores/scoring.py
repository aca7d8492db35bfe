"""Sphere (S^2) and circle (S^1) caging scores of every geodesic ball (paper Sec. III, IV-B/C).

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
no face. Angles are atan2(|a x b|, a . b), so a zero-length edge gives angle 0, never NaN.

G_r(p), the geodesic ball.  Vertex set ``{q : dist(p, q) <= r (1 + 1e-12)}``, always
containing p, with ``dist`` one of
``hops`` (the paper: "the number of vertices in the shortest edge-path between them",
scaled by the mean edge length ē). ``hop_distance`` says how a path is counted:
``vertices`` (the paper's words): a path of k edges has k + 1 vertices, p itself
included, so q is in the ball when (k + 1) ē <= r, i.e. k <= floor(r / ē) - 1 (p is in
its own ball even when r < 2 ē); ``edges`` (this project before): k ē <= r, one ring
more;
``edges`` (shortest edge-path length) or ``heat`` (heat-method geodesic distance,
potpourri3d, per connected component; a non-finite solver value counts as unreachable).
Its submesh is the set of faces whose three vertices are in the ball. A ball never
leaves the connected component of p; a vertex in no face is alone in its ball.

S_r(p) = sum of K(v) over the vertices of G_r(p).

Z_r(p), A_r(p).  Centre of mass (mean position) of the ball's vertices, and the unit
eigenvector of their covariance (population, 1/n) with the largest eigenvalue, signed so
that its largest-magnitude coordinate is positive (for a one-vertex ball: (0, 0, 1)).

Concave centre.  p is concave when ``(x_p - mean of its 1-ring neighbours) . n_p <
-1e-9 * mean edge length``, n_p being the area-weighted vertex normal, outward: face order
gives the normal, and for a closed component with negative signed volume it is flipped.
Flat and saddle-flat centres (the umbrella vector in the tangent plane) are not concave.

P_r(p) and W_r(p), the winding path and angles (``endpoints``, ``swept`` and the
paper-literal ``paper``): geocage/scores/winding.py.

Ranking (``ranking``): ``paper`` (S by S among non-concave centres, S^1 by W, ties to the
lower index) or ``holdable`` (closed rings count only when they wind round Z or are real
handles, ties by slip margin; S^2 also without balls that bend toward the hand, ties by
S at r / 2): geocage/scores/ranking.py.

Speed: the balls are bit-packed (geocage/scores/geodesic.py); the moments are one membership
product per cluster of centres; seeds and chains are walked for all centres at once, one
face per numpy step. Nothing loops over vertices in Python; holdable tie-breaks are
computed only for the candidates that can win.
"""

from __future__ import annotations

from numbers import Integral, Real
from typing import NamedTuple

import numpy as np
from scipy.sparse import csr_matrix

from geocage.scores import ranking as rankings
from geocage.scores.curvature import edge_face_counts, gauss_curvature
from geocage.scores.geodesic import (DIST_RTOL, MeshGraph, ball_moments, distance_balls, edge_distances,
                                     face_components, heat_distances, hop_balls, mesh_graph, principal_axes)
from geocage.scores.winding import face_twins, plane_frames, unique_crossings, winding_paths

GEODESICS = ("hops", "edges", "heat")
WINDINGS = ("endpoints", "swept")
HOP_DISTANCES = ("vertices", "edges")
CONCAVE_TOL = 1e-9     # concavity threshold on the umbrella . normal, times the mean edge length
SCORE_TIE_TOL = rankings.TIE_TOL   # scores this close are tied in the rankings
TWO_PI = 2.0 * np.pi


# ----------------------------------------------------------------------------- inputs

def check_inputs(vertices, faces, radius, geodesic, winding, hop_distance="vertices", ranking="holdable",
                 min_ring_edges=4.0, slip_cone=60.0) -> tuple[np.ndarray, np.ndarray, float]:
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
    if hop_distance not in HOP_DISTANCES:
        raise ValueError(f"hop_distance must be one of {HOP_DISTANCES}, got {hop_distance!r}")
    if ranking not in rankings.RANKINGS:
        raise ValueError(f"ranking must be one of {rankings.RANKINGS}, got {ranking!r}")
    if isinstance(min_ring_edges, (bool, np.bool_)) or not isinstance(min_ring_edges, Real) \
            or not min_ring_edges >= 0:
        raise ValueError(f"min_ring_edges must be a real number >= 0, got {min_ring_edges!r}")
    if isinstance(slip_cone, (bool, np.bool_)) or not isinstance(slip_cone, Real) or not 0 <= slip_cone < 90:
        raise ValueError(f"slip_cone must be a number of degrees in [0, 90), got {slip_cone!r}")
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


def outward_normals(vertices: np.ndarray, faces: np.ndarray, boundary: np.ndarray,
                    components: tuple[int, np.ndarray] | None = None) -> np.ndarray:
    """Unit area-weighted vertex normals, flipped on closed components of negative volume.

    Returns (n, 3) float64; zero rows for vertices in no face. ``components``: what
    :func:`face_components` returns, if already known.
    """
    n = len(vertices)
    p = vertices[faces]
    face_normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    normal = np.zeros((n, 3))
    for axis in range(3):
        normal[:, axis] = np.bincount(faces.ravel(), weights=np.repeat(face_normal[:, axis], 3), minlength=n)
    n_comp, label = face_components(faces, n) if components is None else components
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
    geodesic, winding_method, hop_distance, ranking : str
    mean_edge_length : float
    gauss_curvature : (n,) float64
    boundary : (n,) bool
    normals : (n, 3) float64, outward unit vertex normals.
    ball_sizes : (n,) int64, |G_r(p)|.
    sphere_score : (n,) float64, S_r(p).
    centres, axes : (n, 3) float64, Z_r(p) and A_r(p).
    winding : (n,) float64, the W the S^1 ranking uses: ``winding_method``'s value, with
        the holdable closed-ring rule applied under ``ranking="holdable"``.
    winding_endpoints, winding_swept, winding_paper : (n,) float64, the variants of
        geocage/scores/winding.py.
    closed_non_separating : (n,) bool, closed rings that do not separate their surface
        (computed only where the holdable rule needs it, else False).
    concave : (n,) bool
    bends_toward_hand : (n,) bool, (Z_r(p) - x_p) . n_p > 0.
    max_hops : int or None, the hop limit ("hops" only): floor(r (1 + 1e-12) / mean edge
        length), minus one for ``hop_distance="vertices"`` (at least 0).
    inconsistent_edges : int, edges of two faces that run the same way in both (faces
        not consistently oriented there: winding paths are cut at them).
    dropped_faces : dict, counts of ``degenerate`` and ``duplicate`` faces dropped.
    """

    def __init__(self, **fields):
        self._balls = fields.pop("balls")
        self._paths = fields.pop("paths")
        self._half_score = fields.pop("half_score")
        self._margins = fields.pop("margins")
        self.__dict__.update(fields)
        self._rankings: dict = {}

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
        """P_r(p) as an edge path: ordered vertex indices, (k,) int64 (see geocage/scores/winding.py).

        Consecutive entries are joined by a mesh edge; a closed path ends with its first
        vertex; empty when the ball has no link.
        """
        p = self._vertex(p)
        sequence = self._paths.vertex[self._paths.ptr[p]:self._paths.ptr[p + 1]]
        if len(sequence) == 0:
            return sequence.copy()
        return sequence[np.concatenate([[True], sequence[1:] != sequence[:-1]])]

    def path_closed(self, p: int) -> bool:
        """Whether P_r(p) is a closed loop."""
        return bool(self._paths.closed[self._vertex(p)])

    def ring_perimeter(self, p: int) -> float:
        """Length of P_r(p)'s crossing-point polygon in Pi (object units)."""
        return float(self._paths.perimeter[self._vertex(p)])

    def slip_margin(self, p: int) -> float:
        """How far P_r(p) would have to grow to slide off its easier side (geocage/scores/ranking.py)."""
        return float(self._margins.margin(self._vertex(p)))

    def half_radius_sphere_score(self, p: int) -> float:
        """S of the ball of radius r / 2 at p (the holdable S^2 tie-break)."""
        return float(self._half_score()[self._vertex(p)])

    def ring_centre(self, p: int) -> np.ndarray:
        """Centre of P_r(p): the mean of its crossing points (a closed ring's, each once), on Pi;
        Z_r(p) for an open path or none. (3,)."""
        p = self._vertex(p)
        if not self._paths.closed[p]:
            return self.centres[p].copy()
        part = self._paths.crossings(p)
        e1, e2 = plane_frames(self.axes[p:p + 1])
        return (self.centres[p] + self._paths.plane_x[part].mean() * e1[0]
                + self._paths.plane_y[part].mean() * e2[0])

    def axis(self, p: int) -> np.ndarray:
        """A_r(p), (3,) unit vector."""
        return self.axes[self._vertex(p)].copy()

    def centre(self, p: int) -> np.ndarray:
        """Z_r(p), (3,)."""
        return self.centres[self._vertex(p)].copy()

    def sphere_eligible(self) -> np.ndarray:
        """Centres the S^2 ranking considers: non-concave (and, holdable, not bending toward the hand)."""
        eligible = ~self.concave
        if self.ranking == "holdable":
            eligible &= ~self.bends_toward_hand
        return eligible

    def best_sphere(self, n: int | None = None) -> np.ndarray:
        """Eligible centres by S_r descending, then (holdable) S_{r/2} descending, then index; first n, or all."""
        n = _count(n)
        if ("S2", n) not in self._rankings:
            tiebreak = None if self.ranking == "paper" else (lambda p: self._half_score()[p])
            self._rankings["S2", n] = rankings.rank(self.sphere_score, self.sphere_eligible(), n, tiebreak)
        return self._rankings["S2", n].copy()

    def best_circle(self, n: int | None = None) -> np.ndarray:
        """All vertices by W_r descending, then (holdable) slip margin descending and nearness of p to
        its ring's plane, then index; first n, or all."""
        n = _count(n)
        if ("S1", n) not in self._rankings:
            everyone = np.ones(self.n_vertices, dtype=bool)
            if self.ranking == "paper":
                self._rankings["S1", n] = rankings.rank(self.winding, everyone, n)
            else:
                height = np.abs(np.einsum("ij,ij->i", self.vertices - self.centres, self.axes))
                self._rankings["S1", n] = rankings.rank(self.winding, everyone, n, self._margins,
                                                        self._margins.upper_bounds, second=-height)
        return self._rankings["S1", n].copy()

    def summary(self) -> dict:
        """Sizes and score ranges, plain Python types, for a stage's log or meta.json."""
        sizes = self.ball_sizes
        return {
            "vertices": self.n_vertices, "faces": len(self.faces), "dropped_faces": dict(self.dropped_faces),
            "radius": self.radius, "geodesic": self.geodesic, "hop_distance": self.hop_distance,
            "winding": self.winding_method, "ranking": self.ranking,
            "mean_edge_length": self.mean_edge_length, "max_hops": self.max_hops,
            "ball_size": {"min": int(sizes.min()), "median": float(np.median(sizes)), "max": int(sizes.max())},
            "sphere_score": {"min": float(self.sphere_score.min()), "max": float(self.sphere_score.max())},
            "winding_angle": {"min": float(self.winding.min()), "max": float(self.winding.max())},
            "winding_paper": {"min": float(self.winding_paper.min()), "max": float(self.winding_paper.max())},
            "closed_paths": int(self._paths.closed.sum()),
            "closed_non_separating": int(self.closed_non_separating.sum()), "concave": int(self.concave.sum()),
            "bends_toward_hand": int(self.bends_toward_hand.sum()),
            "boundary_vertices": int(self.boundary.sum()), "inconsistent_edges": self.inconsistent_edges,
        }


def _count(n) -> int | None:
    if n is None:
        return None
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, Integral) or n < 0:
        raise ValueError(f"n must be None or an int >= 0, got {n!r}")
    return int(n)


# ----------------------------------------------------------------------------- entry point

def _balls(graph, vertices, faces, radius, geodesic, hop_distance, heat=None):
    """G_r(p) of every vertex, and the hop limit (None unless geodesic == "hops")."""
    if geodesic == "hops":
        hops = int(np.floor(radius / graph.mean_edge_length * (1 + DIST_RTOL)))
        if hop_distance == "vertices":
            hops -= 1  # a path of k edges has k + 1 vertices, p included
        max_hops = int(min(max(hops, 0), len(vertices)))
        return hop_balls(graph, vertices, max_hops), max_hops
    if geodesic == "edges":
        return distance_balls(vertices, edge_distances(graph, radius), radius), None
    return distance_balls(vertices, heat if heat is not None else heat_distances(vertices, faces), radius), None


def score_mesh(vertices, faces, radius, geodesic: str = "hops", winding: str = "endpoints",
               hop_distance: str = "vertices", ranking: str = "holdable",
               min_ring_edges: float = 4.0, slip_cone: float = 60.0) -> ScoreResult:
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
        Which winding angle an open path's W is.
    hop_distance : {"vertices", "edges"}
        How "hops" counts a path: its vertices (the paper) or its edges (one ring more).
    ranking : {"holdable", "paper"}
        How the best centres are chosen (geocage/scores/ranking.py).
    min_ring_edges : float >= 0
        holdable: a non-separating closed ring counts as a full winding only if its
        polygon is at least this many mean edge lengths round.
    slip_cone : float in [0, 90)
        holdable: the slip margin is the smallest over slides along A and along
        directions tilted from A up to this many degrees (0: along A only).

    Returns
    -------
    ScoreResult

    Raises
    ------
    ValueError
        On malformed input; the message names the argument, what was expected and what came.

    See the module docstring for the exact definitions.
    """
    vertices, faces, radius = check_inputs(vertices, faces, radius, geodesic, winding, hop_distance, ranking,
                                           min_ring_edges, slip_cone)
    surface = _surface(vertices, faces)
    graph, faces, curvature = surface.graph, surface.faces, surface.curvature
    heat = heat_distances(vertices, faces) if geodesic == "heat" else None
    balls, max_hops = _balls(graph, vertices, faces, radius, geodesic, hop_distance, heat)
    label = surface.components[1]
    sizes, sphere, centres, axes_cov = ball_moments(balls, vertices, curvature, label)
    axes = principal_axes(axes_cov, label)
    frames = plane_frames(axes)
    whole = sizes == np.bincount(label)[label]  # balls that are their centre's whole component
    paths, edge_faces, inconsistent = _paths(vertices, faces, balls, graph, centres, axes, surface.edge_faces,
                                             frames, whole)
    chosen = paths.endpoints if winding == "endpoints" else paths.swept
    final, non_separating, parity = _ranked_winding(chosen, paths, surface, edge_faces, ranking, min_ring_edges)
    margins = rankings.SlipMargins(vertices, graph.edges, surface.components[1], centres, axes, paths, non_separating,
                                   frames, parity, slip_cone=slip_cone)
    half_score = _half_radius_score(graph, vertices, faces, radius, geodesic, hop_distance, heat, curvature)
    return ScoreResult(
        vertices=vertices, faces=faces, face_index=surface.face_index, radius=radius, geodesic=geodesic,
        winding_method=winding, hop_distance=hop_distance, ranking=ranking, mean_edge_length=surface.mean_edge,
        gauss_curvature=curvature, boundary=surface.boundary, normals=surface.normals, ball_sizes=sizes,
        sphere_score=sphere, centres=centres, axes=axes, winding=final, winding_endpoints=paths.endpoints,
        winding_swept=paths.swept, winding_paper=paths.paper, closed_non_separating=non_separating,
        concave=surface.concave, bends_toward_hand=rankings.bends_toward_hand(vertices, centres, surface.normals),
        max_hops=max_hops, inconsistent_edges=inconsistent, dropped_faces=surface.dropped,
        balls=balls, paths=paths, half_score=half_score, margins=margins)


class _Surface(NamedTuple):
    """The cleaned mesh and its per-vertex geometry (n vertices, m faces kept).

    Attributes
    ----------
    faces : (m, 3) int64
    face_index : (m,) int64, their rows in the input faces.
    dropped : dict, counts of ``degenerate`` and ``duplicate`` faces dropped.
    graph : MeshGraph
    mean_edge : float, > 0.
    curvature : (n,) float64, K(v).
    boundary : (n,) bool
    components : (int, (n,) int32), what :func:`face_components` returns.
    normals : (n, 3) float64, outward unit vertex normals.
    concave : (n,) bool
    edge_faces : (e,) int64, the faces on each edge of ``graph.edges``.
    """

    faces: np.ndarray
    face_index: np.ndarray
    dropped: dict
    graph: MeshGraph
    mean_edge: float
    curvature: np.ndarray
    boundary: np.ndarray
    components: tuple
    normals: np.ndarray
    concave: np.ndarray
    edge_faces: np.ndarray


def _surface(vertices: np.ndarray, faces: np.ndarray) -> _Surface:
    """Clean the faces and compute the geometry every ball shares.

    vertices : (n, 3) float64 ; faces : (m, 3) int64, checked by :func:`check_inputs`.
    Raises ValueError when no proper face is left or all vertices coincide.
    """
    faces, face_index, n_degenerate, n_duplicate = clean_faces(faces)
    if len(faces) == 0:
        raise ValueError("faces must contain at least one triangle with three distinct vertices, got none")
    edges, edge_faces = edge_face_counts(faces, len(vertices))
    graph = mesh_graph(vertices, faces, edges)
    mean_edge = graph.mean_edge_length
    if not mean_edge > 0:
        raise ValueError("faces must span a surface, got a mean edge length of 0 (all vertices coincide)")
    curvature, boundary = gauss_curvature(vertices, faces, (edges, edge_faces))
    components = face_components(faces, len(vertices))
    normals = outward_normals(vertices, faces, boundary, components)
    concave = concave_centres(vertices, graph.edges, normals, mean_edge)
    return _Surface(faces=faces, face_index=face_index,
                    dropped={"degenerate": n_degenerate, "duplicate": n_duplicate}, graph=graph,
                    mean_edge=mean_edge, curvature=curvature, boundary=boundary, components=components,
                    normals=normals, concave=concave, edge_faces=edge_faces)


def _paths(vertices, faces, balls, graph, centres, axes, edge_faces, frames, whole):
    """The winding paths of every ball, with the mesh's edge-face counts.

    vertices : (n, 3) float64 ; faces : (m, 3) int64 ; centres, axes : (n, 3) float64 ;
    edge_faces : (e,) int64, the number of faces on each unique edge ; frames : the
    planes' (e1, e2), two (n, 3) float64 (``plane_frames``) ; whole : (n,) bool, the balls
    that are their centre's whole component.
    Returns the :class:`~geocage.scores.winding.WindingPaths`, ``edge_faces`` and the
    count of inconsistently oriented edges (int).
    """
    n = len(vertices)
    twins, slots = face_twins(faces, n)
    inconsistent = int((edge_faces == 2).sum() - (twins >= 0).sum() // 2)
    paths = winding_paths(vertices, faces, twins, slots, balls, graph.neighbours, centres, axes, frames=frames,
                          whole=whole)
    return paths, edge_faces, inconsistent


def _ranked_winding(chosen, paths, surface: _Surface, edge_faces, ranking, min_ring_edges):
    """The W the S^1 ranking uses, and what the holdable rule found on the way.

    chosen : (n,) float64, the ``winding`` method's angle ; edge_faces : (e,) int64.
    Returns W (n,) float64 (``chosen`` itself under ``ranking="paper"``), the closed rings
    that do not separate their surface (n,) bool, and the CutParity (None if not built).
    """
    n = len(chosen)
    non_separating = np.zeros(n, dtype=bool)
    parity = None
    if ranking != "holdable":
        return chosen, non_separating, parity
    min_ring = min_ring_edges * surface.mean_edge
    if paths.closed.any():
        parity = rankings.CutParity(n, surface.faces, surface.graph.edges, surface.components[1], edge_faces)
        if parity.valid and parity.generators:
            # every closed ring: the rule needs it for rings not round Z, the slip margin for the others
            use = np.zeros(len(paths.edge_u), dtype=bool)
            use[unique_crossings(paths.ptr, paths.closed, np.nonzero(paths.closed)[0])[1]] = True
            non_separating = parity.non_separating(paths.ptr, paths.edge_u, paths.edge_w, use)
    return rankings.holdable_winding(chosen, paths, non_separating, min_ring), non_separating, parity


def _half_radius_score(graph, vertices, faces, radius, geodesic, hop_distance, heat, curvature):
    """S of every ball of radius r / 2, computed on first call and kept: a callable
    () -> (n,) float64 (the holdable S^2 tie-break)."""
    half = {}

    def half_score() -> np.ndarray:
        if "S" not in half:
            half_balls, _ = _balls(graph, vertices, faces, radius / 2, geodesic, hop_distance, heat)
            half["S"] = ball_moments(half_balls, vertices, curvature)[1]
        return half["S"]

    return half_score


def best_centres(result: ScoreResult) -> tuple[int, int]:
    """The best S^2 centre (among the eligible; the best of all vertices if none is) and the best S^1 centre."""
    sphere = result.best_sphere(1)
    if len(sphere) == 0:
        sphere = rankings.rank(result.sphere_score, np.ones(result.n_vertices, dtype=bool), 1)
    return int(sphere[0]), int(result.best_circle(1)[0])


def finite_or_none(value: float) -> float | None:
    """``value`` as a Python float, or None when it is not finite (for JSON)."""
    return float(value) if np.isfinite(value) else None
