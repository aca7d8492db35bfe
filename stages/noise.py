"""noise: the perturbed point cloud of Algorithm 1 (geocage.mesh.noise), written as ``points.ply``.
"""

from __future__ import annotations

from geocage.mesh.io import read_ply, write_ply
from geocage.mesh.noise import noisy_points
from geocage.reporting import recording

LIBRARIES = ("numpy",)


def run(ctx) -> dict:
    vertices, faces = read_ply(ctx.inputs["original"] / "mesh.ply")
    points, normals = noisy_points(vertices, faces, ctx.params["sigma"], ctx.params["min_points"],
                                   ctx.params["seed"])
    write_ply(ctx.out / "points.ply", points, normals=normals)
    recording.log_points(ctx.rec, f"{ctx.entity}/points", points, radius=0.003)
    return {"points": len(points), "original_vertices": len(vertices),
            "surface_samples": max(0, len(points) - len(vertices))}
