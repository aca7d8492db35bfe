"""remesh: an almost equilateral mesh of about ``target_vertices`` vertices, as ``mesh.ply``.

A thin runner: it reads the reconstruction, calls geocage.mesh.remesh.isotropic_remesh,
checks that the result is closed and manifold (and warns if the Euler characteristic
changed), and writes the mesh, its edge-length figures (geocage.mesh.io) and its
recording.
"""

from __future__ import annotations

from geocage.mesh.io import edge_length_stats, read_ply, topology, write_ply
from geocage.mesh.remesh import RemeshError, isotropic_remesh
from geocage.reporting import recording


def run(ctx) -> dict:
    vertices, faces = read_ply(ctx.inputs["mesh"] / "mesh.ply")
    before = topology(vertices, faces)
    out_v, out_f, info = isotropic_remesh(vertices, faces, **ctx.params)
    after = topology(out_v, out_f)
    if not after.closed_manifold:
        raise RemeshError(f"remeshed surface is not closed and manifold ({after.as_dict()})")
    if after.euler != before.euler:
        ctx.warn(f"remeshing changed the Euler characteristic from {before.euler} to {after.euler}")
    stats = edge_length_stats(out_v, out_f)
    write_ply(ctx.out / "mesh.ply", out_v, out_f)
    recording.log_mesh(ctx.rec, f"{ctx.entity}/mesh", out_v, out_f, color=(150, 200, 150))
    recording.log_text(ctx.rec, f"{ctx.entity}/edge_lengths",
                       f"vertices {after.vertices}, edge length mean {stats['edge_mean']:.4f}, "
                       f"std {stats['edge_std']:.4f}, max deviation {stats['edge_max_deviation']:.1%}, "
                       f"within 30 %: {stats['edges_within_30pct']:.2%}")
    return {**info, **after.as_dict(), **stats, "input_euler": before.euler,
            "watertight": after.closed_manifold}
