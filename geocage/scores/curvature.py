"""Discrete total Gauss curvature K(v) of a triangle mesh: the angle defect.

``2 pi - sum of the face angles at v`` for an interior vertex; ``pi - sum`` for a vertex
on a boundary edge (an edge of exactly one face), the geodesic-curvature convention under
which sum_v K(v) = 2 pi chi holds for surfaces with boundary too; 0 for a vertex in no
face. Angles are atan2(|a x b|, a . b), so a zero-length edge gives angle 0, never NaN.
"""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi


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


def gauss_curvature(vertices: np.ndarray, faces: np.ndarray,
                    edge_counts: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Discrete total Gauss curvature K(v) (angle defect) and the boundary-vertex flags.

    vertices : (n, 3) float64 ; faces : (m, 3) int64, no degenerate faces ; edge_counts :
    what :func:`edge_face_counts` returns for them, if already known.
    Returns K (n,) float64 and boundary (n,) bool; see the module doc for the conventions.
    """
    n = len(vertices)
    angle_sum = np.bincount(faces.ravel(), weights=corner_angles(vertices, faces).ravel(), minlength=n)
    in_face = np.bincount(faces.ravel(), minlength=n) > 0
    edges, counts = edge_face_counts(faces, n) if edge_counts is None else edge_counts
    boundary = np.zeros(n, dtype=bool)
    boundary[edges[counts == 1].ravel()] = True
    full_angle = np.where(boundary, np.pi, TWO_PI)
    return np.where(in_face, full_angle - angle_sum, 0.0), boundary
