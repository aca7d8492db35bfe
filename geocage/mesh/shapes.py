"""Synthetic objects for tests, benchmarks and renderings, as convex parts in object
units (bounding radius about 1): what the physics stages take from ``parts.npz``."""

from __future__ import annotations

import numpy as np


def dumbbell_parts(sections: int = 24) -> list[tuple[np.ndarray, np.ndarray]]:
    """The project's dumbbells as three convex parts: balls of radius 0.35 at x = +-0.7 and
    a bar of radius 0.12 along x (``sections`` sides), all scaled by 1 / 1.05 to bounding
    radius 1. Returns ``[(vertices (n, 3) float, faces (m, 3) int)]`` per part."""
    import trimesh

    left = trimesh.creation.icosphere(subdivisions=3, radius=0.35)
    right = left.copy()
    left.apply_translation([-0.7, 0.0, 0.0])
    right.apply_translation([0.7, 0.0, 0.0])
    bar = trimesh.creation.cylinder(radius=0.12, height=1.4, sections=sections)
    bar.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    return [(mesh.vertices / 1.05, mesh.faces) for mesh in (left, right, bar)]
