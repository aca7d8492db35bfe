"""noise: the perturbed point cloud of Algorithm 1 ("remove all faces, add uniform noise").

Points are the original's vertices. When the original has fewer than ``min_points``
vertices (the cow has 2,903), uniform area-weighted samples of its surface are added
first, so that Poisson reconstruction sees a dense enough cloud. Then every point
moves by independent uniform noise in [-sigma, sigma] per coordinate, sigma in units
of the bounding-sphere radius (= 1). Deterministic from the task's seed.
"""

from __future__ import annotations

import numpy as np

from geocage import recording
from geocage.meshio import read_ply, write_ply

SOURCES = ("geocage/meshio.py",)
LIBRARIES = ("numpy",)


def sample_surface(vertices: np.ndarray, faces: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` points uniformly distributed on the triangle mesh's surface, (count, 3)."""
    tri = vertices[faces]
    areas = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    chosen = rng.choice(len(faces), size=count, p=areas / areas.sum())
    u, v = rng.random((2, count))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tri[chosen]
    return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])


def noisy_points(vertices: np.ndarray, faces: np.ndarray, sigma: float, min_points: int, seed: int) -> np.ndarray:
    """The noisy point cloud, (max(n, min_points), 3) float64.

    vertices : (n, 3) float, object units ; faces : (m, 3) int ; sigma >= 0."""
    rng = np.random.default_rng(seed)
    points = np.asarray(vertices, dtype=np.float64)
    if len(points) < min_points:
        points = np.vstack([points, sample_surface(points, faces, min_points - len(points), rng)])
    return points + rng.uniform(-sigma, sigma, size=points.shape)


def run(ctx) -> dict:
    vertices, faces = read_ply(ctx.inputs["original"] / "mesh.ply")
    points = noisy_points(vertices, faces, ctx.params["sigma"], ctx.params["min_points"], ctx.params["seed"])
    write_ply(ctx.out / "points.ply", points)
    recording.log_mesh(ctx.rec, f"{ctx.entity}/original", vertices, faces)
    recording.log_points(ctx.rec, f"{ctx.entity}/points", points, radius=0.003)
    return {"points": len(points), "original_vertices": len(vertices),
            "surface_samples": max(0, len(points) - len(vertices))}
