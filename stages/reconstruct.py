"""reconstruct: a closed, manifold surface from the noisy point cloud, as ``mesh.ply``.

A thin runner: it reads ``points.ply`` (points and normals), calls
geocage.mesh.reconstruct.reconstruct_surface (normals, screened Poisson, checks and
repairs are documented there), and writes the mesh and its recording.
"""

from __future__ import annotations

from geocage.mesh.io import read_ply_normals, write_ply
from geocage.mesh.reconstruct import reconstruct_surface
from geocage.reporting import recording


def run(ctx) -> dict:
    points, carried = read_ply_normals(ctx.inputs["points"] / "points.ply")
    vertices, faces, info = reconstruct_surface(points, carried, **ctx.params)
    write_ply(ctx.out / "mesh.ply", vertices, faces)
    recording.log_mesh(ctx.rec, f"{ctx.entity}/mesh", vertices, faces, color=(120, 170, 220))
    if info["poisson_components_dropped"]:
        ctx.warn(f"dropped {info['poisson_components_dropped']} small Poisson component(s)")
    return info
