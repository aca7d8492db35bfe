"""load: an object's mesh file, checked, repaired and normalised, as ``mesh.ply``.

A thin runner: it reads and checks the file (geocage.mesh.io.load_user_mesh: welds
duplicate vertices, drops degenerate and duplicate faces), repairs it
(geocage.mesh.objects: orientation, holes, overlapping components), normalises it
(geocage.mesh.normalise), warns about every repair, writes ``mesh.ply`` and logs the
normalised mesh to the recording.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from geocage.mesh.io import load_user_mesh, topology, write_ply
from geocage.mesh.normalise import normalise
from geocage.mesh.objects import close_holes, join_components, repair_orientation
from geocage.reporting import recording

# used through trimesh (its boolean union engine), so the imports do not show it; the key
# holds its version beside those of every library the stage's code imports
LIBRARIES = ("manifold3d",)


def run(ctx) -> dict:
    vertices, faces, repairs = load_user_mesh(ctx.context["path"], ctx.params["merge_tolerance"])
    path = Path(ctx.context["path"]).name  # messages and meta name the file, never the machine's folders
    if repairs["merged_vertices"]:
        ctx.warn(f"{path}: welded {repairs['merged_vertices']} vertices onto others at the same position "
                 "(STL files, and meshes split at texture seams, come like this)")
    if repairs["dropped_degenerate_faces"] or repairs["dropped_duplicate_faces"]:
        ctx.warn(f"{path}: dropped {repairs['dropped_degenerate_faces']} zero-area and "
                 f"{repairs['dropped_duplicate_faces']} duplicate faces")
    faces, oriented = repair_orientation(vertices, faces)
    repairs.update(oriented)
    if oriented["flipped_faces"]:
        ctx.warn(f"{path}: flipped {oriented['flipped_faces']} faces whose winding disagreed with their "
                 "neighbours'")
    if oriented["inverted_components"]:
        ctx.warn(f"{path}: turned {oriented['inverted_components']} inside-out part(s) outward")
    vertices, faces, holes = close_holes(vertices, faces)
    repairs.update(holes)
    if holes["closed_boundary_edges"]:
        ctx.warn(f"{path}: closed its holes ({holes['closed_boundary_edges']} boundary edges) with new faces, "
                 "so that the object is a solid")
    vertices, faces, joined = join_components(vertices, faces)
    repairs.update(joined)
    if joined["joined_components"]:
        ctx.warn(f"{path}: joined its {joined['joined_components']} closed components into their union "
                 f"({joined['components_after_join']} solid(s) left), so that no faces lie inside the object")
    topo = topology(vertices, faces)
    if not topo.closed_manifold:
        ctx.warn(f"{path}: not a closed manifold surface ({topo.boundary_edges} boundary edges, "
                 f"{topo.nonmanifold_edges} non-manifold edges); later stages work on its reconstruction")
    if topo.components > 1:
        ctx.warn(f"{path}: has {topo.components} connected components; they are kept as one object, but "
                 "reconstruct keeps only the largest component of each noisy reconstruction")
    unit, centre, radius = normalise(vertices, ctx.params["normalize"], ctx.params["rotate"])
    if ctx.params["normalize"] == "none":
        extent = float(np.linalg.norm(unit, axis=1).max())
        if not 0.1 <= extent <= 10.0:
            ctx.warn(f"{path}: not normalised (normalize: none) and {extent:.3g} file units from the origin at "
                     "most: ball radii pi / s are in file units, so normalize: bounding_sphere is likely meant")
    write_ply(ctx.out / "mesh.ply", unit, faces)
    recording.log_mesh(ctx.rec, f"{ctx.entity}/original", unit, faces)
    return {**topo.as_dict(), **repairs, "source": path, "source_centre": centre.tolist(), "source_radius": radius}
