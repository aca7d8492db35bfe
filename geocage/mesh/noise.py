"""The noise model: the perturbed point cloud of Algorithm 1 ("remove all faces, add uniform noise").

Points are the original's vertices. When the original has fewer than ``min_points``
vertices (the cow has 2,903), uniform area-weighted samples of its surface are added
first, so that Poisson reconstruction sees a dense enough cloud. Then every point
moves by independent uniform noise in [-sigma, sigma] per coordinate, sigma in units
of the bounding-sphere radius (= 1). Deterministic from the task's seed.

Each point also carries the normal of the surface it came from (the vertex normal, or
the face normal of a surface sample), unchanged by the noise: that is what MeshLab
keeps when the faces of a mesh are removed, and ``reconstruct`` can use it
(``normals: carried``) instead of estimating normals from the noisy points.
"""

from __future__ import annotations

import numpy as np


def sample_surface(vertices: np.ndarray, faces: np.ndarray, count: int,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``count`` points uniformly distributed on the triangle mesh's surface, (count, 3),
    and the indices of the faces they lie on, (count,)."""
    tri = vertices[faces]
    areas = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    chosen = rng.choice(len(faces), size=count, p=areas / areas.sum())
    u, v = rng.random((2, count))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tri[chosen]
    return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0]), chosen


def noisy_points(vertices: np.ndarray, faces: np.ndarray, sigma: float, min_points: int,
                 seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The noisy point cloud and the source normals of its points, both (max(n, min_points), 3).

    vertices : (n, 3) float, object units ; faces : (m, 3) int ; sigma >= 0."""
    import trimesh

    rng = np.random.default_rng(seed)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    points = np.asarray(vertices, dtype=np.float64)
    normals = np.asarray(mesh.vertex_normals, dtype=np.float64)
    if len(points) < min_points:
        extra, chosen = sample_surface(points, faces, min_points - len(points), rng)
        points = np.vstack([points, extra])
        normals = np.vstack([normals, mesh.face_normals[chosen]])
    return points + rng.uniform(-sigma, sigma, size=points.shape), normals
