"""load: read an object's mesh file, check it, repair what can be repaired, and normalise it.

Output ``mesh.ply``: the original object, rotated as asked and moved so that its
minimal bounding sphere has centre 0 and radius R_b = 1 (object units). Every later
geometry stage works in these units; the simulation scales them to metres, so the
file's own unit (millimetres, metres) does not matter.

Meshes as people have them are accepted, each repair with a warning that says what was
done: vertices split at texture (UV) seams are welded by position, zero-area and
duplicate faces dropped, inconsistent face winding made consistent, inside-out parts
turned outward, holes closed, and closed components that overlap joined into their union
(geocage/objects.py); components that stay apart are kept (the reconstruction of each
noisy sample keeps its largest part).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from geocage import recording
from geocage.meshio import load_user_mesh, topology, write_ply
from geocage.objects import close_holes, join_components, repair_orientation

SOURCES = ("geocage/meshio.py", "geocage/objects.py")
LIBRARIES = ("trimesh",)


def rotation_matrix(degrees_xyz) -> np.ndarray:
    """(3, 3) rotation: about x, then y, then z, angles in degrees."""
    ax, ay, az = np.radians(np.asarray(degrees_xyz, dtype=np.float64))
    rx = np.array([[1, 0, 0], [0, np.cos(ax), -np.sin(ax)], [0, np.sin(ax), np.cos(ax)]])
    ry = np.array([[np.cos(ay), 0, np.sin(ay)], [0, 1, 0], [-np.sin(ay), 0, np.cos(ay)]])
    rz = np.array([[np.cos(az), -np.sin(az), 0], [np.sin(az), np.cos(az), 0], [0, 0, 1]])
    return rz @ ry @ rx


def normalise(vertices: np.ndarray, method: str = "bounding_sphere", rotate=(0, 0, 0)):
    """Rotate, then centre and scale ``vertices`` (n, 3) to the unit bounding sphere.

    Returns (vertices (n, 3), centre (3,), radius) where centre and radius are those
    of the minimal bounding sphere of the rotated input (trimesh.nsphere)."""
    rotated = np.asarray(vertices, dtype=np.float64) @ rotation_matrix(rotate).T
    if method == "none":
        return rotated, np.zeros(3), 1.0
    centre, radius = trimesh.nsphere.minimum_nsphere(rotated)
    if not radius > 0:
        raise ValueError("the mesh has zero extent: all vertices coincide")
    return (rotated - centre) / radius, np.asarray(centre), float(radius)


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
