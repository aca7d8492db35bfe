"""noise: the perturbed point cloud of Algorithm 1, as ``points.ply``.

A thin runner: it reads the original ``mesh.ply``, calls geocage.mesh.noise.noisy_points
(the noise model is documented there), writes the points with their carried normals and
logs the cloud to the recording.
"""

from __future__ import annotations

from geocage.mesh.io import read_ply, write_ply
from geocage.mesh.noise import noisy_points
from geocage.reporting import recording


def run(ctx) -> dict:
    vertices, faces = read_ply(ctx.inputs["original"] / "mesh.ply")
    points, normals = noisy_points(vertices, faces, ctx.params["sigma"], ctx.params["min_points"],
                                   ctx.params["seed"])
    write_ply(ctx.out / "points.ply", points, normals=normals)
    recording.log_points(ctx.rec, f"{ctx.entity}/points", points, radius=0.003)
    return {"points": len(points), "original_vertices": len(vertices),
            "surface_samples": max(0, len(points) - len(vertices))}
