"""Objects as people have them: folders of mesh files, ``pkg:`` paths, and meshes that need a repair.

Used by :mod:`geocage.workflow.params` (discovery and ``pkg:`` paths, before validation),
:mod:`geocage.hands.urdf` (``pkg:`` paths of URDF files) and ``stages/load.py`` (the
repairs). Nothing here writes a file: :func:`discover` reads folder listings, the repairs
take and return arrays.

``discover(patterns, base)``
    ``objects_dir`` in params.yaml names a folder (every mesh file in it, not recursive),
    a file or a glob (``data/raw/mine/*.obj``, ``pkg:pybullet_data/*.obj``), or a list of them.
    Each file becomes an object named by its file stem, *slugged*: lower case, every run
    of characters other than a-z and 0-9 as one ``_``, trimmed (``My Mug (2).OBJ`` ->
    ``my_mug_2``). Two files with the same slug are an error that names both.

``resolve_path(value, base)``
    A path as params and hand files write it: ``pkg:PACKAGE/relative/path`` inside an
    installed package (found by importlib, not imported), an absolute path as it is,
    anything else relative to ``base``.

``repair_orientation(vertices, faces)``
    Faces whose winding disagrees with their neighbours' are flipped (trimesh's
    fix_winding), and a component whose faces enclose negative volume about its centroid
    (closed, or nearly, as a scan with holes) is turned inside out, so that face normals
    point out: the noise stage carries the surface's normals to the points that Poisson
    reconstructs from, and inward normals make Poisson close the wrong side.

``close_holes(vertices, faces)`` and ``join_components(vertices, faces)``
    Holes closed with new faces (MeshLab), and closed components that overlap or touch
    joined into their union (manifold3d), so that the object is a solid without faces
    inside it.
"""

from __future__ import annotations

import glob
import importlib.util
import re
from pathlib import Path

import numpy as np

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off")
NAME_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_\-]{0,63}$")


class DiscoveryError(ValueError):
    """A folder or glob of objects_dir that cannot be used; the message names it."""


def slug(stem: str) -> str:
    """``"My Mug (2)"`` -> ``"my_mug_2"``: lower case, other characters as single ``_``, at most 64."""
    return re.sub(r"[^a-z0-9]+", "_", stem.lower()).strip("_")[:64].rstrip("_")


def package_root(package: str) -> Path | None:
    """The folder of an installed package (what ``pkg:PACKAGE/...`` paths start from), or None."""
    found = importlib.util.find_spec(package)
    if found is None or not found.submodule_search_locations:
        return None
    return Path(list(found.submodule_search_locations)[0])


class PackageNotInstalled(LookupError):
    """A ``pkg:PACKAGE/...`` path names a package that is not installed."""


def package_path(value: str) -> tuple[Path, Path]:
    """``pkg:PACKAGE/relative/path`` -> (the installed package's folder, the path inside it).
    Raises PackageNotInstalled, whose message names the package and ``value``."""
    package, _, rel = value[4:].partition("/")
    root = package_root(package)
    if root is None:
        raise PackageNotInstalled(f"package {package!r} of {value!r} is not installed")
    return root, root / rel


def resolve_path(value: str, base: Path) -> Path:
    """A path as params and hand files write it: ``pkg:PACKAGE/...`` inside an installed
    package (:func:`package_path`), an absolute path as it is, anything else relative to
    ``base``."""
    if value.startswith("pkg:"):
        return package_path(value)[1]
    path = Path(value)
    return path if path.is_absolute() else base / path


def discover(patterns: str | list[str], base: Path) -> dict[str, str]:
    """Object name -> path string (as ``objects.NAME.path`` takes it) of every mesh file
    that ``patterns`` (a folder or glob, or a list of them; relative to ``base`` or
    ``pkg:PACKAGE/...``) names, in name order. Raises DiscoveryError naming the pattern
    or the files on: a folder or glob with no mesh file, a file name that slugs to
    nothing, two files with one name."""
    found: dict[str, str] = {}
    sources: dict[str, Path] = {}
    for pattern in [patterns] if isinstance(patterns, str) else list(patterns):
        if pattern.startswith("pkg:"):
            package = pattern[4:].partition("/")[0]
            try:
                root, target = package_path(pattern)
            except PackageNotInstalled as error:
                raise DiscoveryError(f"objects_dir: {error}") from None
        else:
            root = None
            target = Path(pattern) if Path(pattern).is_absolute() else base / pattern
        if glob.has_magic(str(target)):
            files = [Path(f) for f in glob.glob(str(target))]
        elif target.is_dir():
            files = list(target.iterdir())
        elif target.is_file():
            files = [target]
        else:
            raise DiscoveryError(f"objects_dir: {pattern!r} is neither a folder, a file nor a glob "
                                 f"({target} not found)")
        files = sorted(f for f in files if f.is_file() and f.suffix.lower() in MESH_SUFFIXES)
        if not files:
            raise DiscoveryError(f"objects_dir: {pattern!r} holds no mesh file "
                                 f"({', '.join(MESH_SUFFIXES)})")
        for file in files:
            name = slug(file.stem)
            if not NAME_PATTERN.match(name):
                raise DiscoveryError(f"objects_dir: {file} gives no usable object name (its stem {file.stem!r} "
                                     "has no letters or digits); rename it")
            if name in sources and sources[name] != file.resolve():
                raise DiscoveryError(f"objects_dir: {sources[name]} and {file} would both be object {name!r}; "
                                     "rename one")
            sources[name] = file.resolve()
            if root is not None:
                found[name] = f"pkg:{package}/{file.resolve().relative_to(root.resolve()).as_posix()}"
            else:
                try:
                    found[name] = file.resolve().relative_to(base.resolve()).as_posix()
                except ValueError:
                    found[name] = str(file.resolve())
    return dict(sorted(found.items()))


def repair_orientation(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, dict]:
    """Faces (m, 3) with consistent winding, outward per component; and what was done:
    ``{"flipped_faces": int, "inverted_components": int}``. vertices (n, 3) float64."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    before = np.asarray(mesh.faces).copy()
    flipped_winding = 0
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        flipped_winding = int((np.asarray(mesh.faces) != before).any(axis=1).sum())
    out = np.asarray(mesh.faces, dtype=np.int64).copy()
    inverted = 0
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(out))
    for label in np.unique(labels):
        part = labels == label
        if not trimesh.Trimesh(vertices, out[part], process=False).is_winding_consistent:
            continue  # a non-manifold piece that fix_winding could not orient: leave it
        corners = vertices[out[part]]                                       # (k, 3, 3)
        centre = corners.reshape(-1, 3).mean(axis=0)
        a, b, c = corners[:, 0] - centre, corners[:, 1] - centre, corners[:, 2] - centre
        volume = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)  # about the centre: holes allowed
        extent = float(np.ptp(corners.reshape(-1, 3), axis=0).max())
        if volume < -1e-6 * extent ** 3:  # an open sheet encloses ~0 either way: left as it is
            out[part] = out[part][:, ::-1]
            inverted += 1
    return out, {"flipped_faces": flipped_winding, "inverted_components": inverted}


def close_holes(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
    """Close every hole of the surface with new faces (MeshLab's close holes, any size), so
    that the object is a solid; vertices (n, 3) float64, faces (m, 3) int64 in, the same
    out, and ``{"closed_boundary_edges": int, "open_boundary_edges": int}`` (edges of the
    holes closed, and of those left: MeshLab leaves a hole whose filling would cut the
    surface, and works on manifold meshes only). A closed surface comes back unchanged."""
    from geocage.mesh.io import topology
    from geocage.sysdeps import meshlab_filter

    before = topology(vertices, faces).boundary_edges
    if not before:
        return vertices, faces, {"closed_boundary_edges": 0, "open_boundary_edges": 0}
    import pymeshlab

    meshset = pymeshlab.MeshSet()
    meshset.add_mesh(pymeshlab.Mesh(vertex_matrix=vertices, face_matrix=faces))
    try:
        meshlab_filter(meshset, "meshing_close_holes")(maxholesize=int(before) + 1, newfaceselected=False)
    except pymeshlab.PyMeshLabException:  # non-manifold input: left as it is
        return vertices, faces, {"closed_boundary_edges": 0, "open_boundary_edges": int(before)}
    mesh = meshset.current_mesh()
    v = np.asarray(mesh.vertex_matrix(), dtype=np.float64)
    f = np.asarray(mesh.face_matrix(), dtype=np.int64)
    after = topology(v, f).boundary_edges
    return v, f, {"closed_boundary_edges": int(before - after), "open_boundary_edges": int(after)}


def join_components(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
    """The union of the surface's closed components (manifold3d), so that pieces which
    overlap or touch (a convex decomposition saved as one file, a model built of parts)
    become one solid without faces inside it; vertices (n, 3), faces (m, 3) in and out,
    and ``{"joined_components": int, "components_after_join": int}``. Only when there are
    several components, every one is closed and some overlap or touch; else the mesh
    comes back unchanged."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(faces))
    count = int(labels.max()) + 1 if len(labels) else 0
    unchanged = {"joined_components": 0, "components_after_join": count}
    if count < 2:
        return vertices, faces, unchanged
    pieces = [trimesh.Trimesh(vertices, faces[labels == label], process=False) for label in range(count)]
    if not all(piece.is_watertight and piece.is_winding_consistent for piece in pieces):
        return vertices, faces, unchanged
    union = trimesh.boolean.union(pieces, engine="manifold")
    if union is None or not len(union.faces) or not union.is_watertight:
        return vertices, faces, unchanged
    # slivers of zero area (from nearly coplanar pieces) have no normal to carry: drop them
    # and close the cracks they leave
    union.update_faces(union.nondegenerate_faces(height=1e-10 * float(np.ptp(union.vertices, axis=0).max())))
    union.remove_unreferenced_vertices()
    if not union.is_watertight:
        trimesh.repair.fill_holes(union)
    after = len(trimesh.graph.connected_components(union.face_adjacency, nodes=np.arange(len(union.faces))))
    if after == count:  # nothing overlapped: keep the pieces as they were
        return vertices, faces, unchanged
    return (np.asarray(union.vertices, dtype=np.float64), np.asarray(union.faces, dtype=np.int64),
            {"joined_components": count, "components_after_join": int(after)})
