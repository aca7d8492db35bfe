"""Mesh files in and out, with the checks every stage relies on.

Artefact meshes are binary little-endian PLY with float64 vertices, so a
round trip is exact and any mesh tool (MeshLab, Blender, trimesh) opens them.
User meshes (OBJ, PLY, STL, OFF) are read with trimesh.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh


class MeshError(ValueError):
    """A mesh file or array is unusable; the message names the file and the problem."""


def write_ply(path: Path, vertices: np.ndarray, faces: np.ndarray | None = None,
              normals: np.ndarray | None = None) -> None:
    """Write a binary PLY with float64 vertices (and optional normals and faces).

    vertices : (n, 3) float ; faces : (m, 3) int or None ; normals : (n, 3) float or None
    """
    vertices = np.ascontiguousarray(vertices, dtype="<f8")
    n = len(vertices)
    fields = [("x", "<f8"), ("y", "<f8"), ("z", "<f8")]
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {n}",
              "property double x", "property double y", "property double z"]
    if normals is not None:
        fields += [("nx", "<f8"), ("ny", "<f8"), ("nz", "<f8")]
        header += ["property double nx", "property double ny", "property double nz"]
    vert = np.empty(n, dtype=fields)
    vert["x"], vert["y"], vert["z"] = vertices.T
    if normals is not None:
        normals = np.asarray(normals, dtype="<f8")
        vert["nx"], vert["ny"], vert["nz"] = normals.T
    face_block = b""
    if faces is not None:
        faces = np.asarray(faces, dtype="<i4").reshape(-1, 3)
        header += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
        rec = np.empty(len(faces), dtype=[("count", "u1"), ("idx", "<i4", (3,))])
        rec["count"] = 3
        rec["idx"] = faces
        face_block = rec.tobytes()
    header.append("end_header")
    with open(path, "wb") as handle:
        handle.write(("\n".join(header) + "\n").encode("ascii"))
        handle.write(vert.tobytes())
        handle.write(face_block)


def read_ply(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a PLY written by :func:`write_ply` (or any triangle PLY) exactly.

    Returns vertices (n, 3) float64 and faces (m, 3) int64 ((0, 3) for a point cloud).
    """
    mesh = trimesh.load(path, file_type="ply", process=False, force=None)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64).reshape(-1, 3)
    return vertices, faces


def read_ply_normals(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Points (n, 3) and their normals (n, 3), or None, of a PLY from :func:`write_ply`."""
    with open(path, "rb") as handle:
        header = []
        while not header or header[-1] != "end_header":
            line = handle.readline()
            if not line:
                raise ValueError(f"{path}: PLY header has no end_header")
            header.append(line.decode("ascii", "replace").strip())
        names = [h.split()[-1] for h in header if h.startswith("property double")]
        count = next(int(h.split()[-1]) for h in header if h.startswith("element vertex"))
        data = np.frombuffer(handle.read(count * 8 * len(names)), dtype="<f8").reshape(count, len(names))
    points = data[:, [names.index(c) for c in ("x", "y", "z")]].astype(np.float64)
    if "nx" not in names:
        return points, None
    return points, data[:, [names.index(c) for c in ("nx", "ny", "nz")]].astype(np.float64)


@dataclass(frozen=True)
class Topology:
    """Counts that say whether a triangle mesh is a closed manifold surface."""

    vertices: int
    faces: int
    components: int
    euler: int
    boundary_edges: int
    nonmanifold_edges: int

    @property
    def closed_manifold(self) -> bool:
        return self.boundary_edges == 0 and self.nonmanifold_edges == 0

    @property
    def genus(self) -> float | None:
        """Genus of a closed manifold with one component, else None."""
        if not self.closed_manifold or self.components != 1:
            return None
        return (2 - self.euler) / 2

    def as_dict(self) -> dict:
        return {
            "vertices": self.vertices, "faces": self.faces, "components": self.components,
            "euler": self.euler, "boundary_edges": self.boundary_edges,
            "nonmanifold_edges": self.nonmanifold_edges, "closed_manifold": self.closed_manifold,
            "genus": self.genus,
        }


def topology(vertices: np.ndarray, faces: np.ndarray) -> Topology:
    """Edge-use counts, components and Euler characteristic of a triangle mesh.

    faces : (m, 3) int. Vertices in no face are not counted in the Euler characteristic.
    """
    faces = np.asarray(faces, dtype=np.int64)
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    used = np.unique(faces)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    components = len(trimesh.graph.connected_components(mesh.face_adjacency, nodes=np.arange(len(faces)))) \
        if len(faces) else 0
    euler = int(len(used) - len(unique) + len(faces))
    return Topology(
        vertices=len(used), faces=len(faces), components=components, euler=euler,
        boundary_edges=int((counts == 1).sum()), nonmanifold_edges=int((counts > 2).sum()),
    )


def edge_length_stats(vertices: np.ndarray, faces: np.ndarray) -> dict:
    """Mean, std and max relative deviation of the unique edge lengths, and the
    fraction of edges within 30 % of the mean (the paper's isotropy figure)."""
    edges = np.unique(np.sort(np.asarray(faces)[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    lengths = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)
    mean = float(lengths.mean())
    deviation = np.abs(lengths - mean) / mean
    return {
        "edge_mean": mean,
        "edge_std": float(lengths.std()),
        "edge_max_deviation": float(deviation.max()),
        "edges_within_30pct": float((deviation <= 0.3).mean()),
    }


def load_user_mesh(path: Path, merge_tolerance: float = 1e-10) -> tuple[np.ndarray, np.ndarray, dict]:
    """Read a user's mesh file and check that it is a usable triangle mesh.

    Raises MeshError naming the file for: missing, empty, unreadable, no triangles,
    NaN or infinite coordinates, faces that index past the vertex array.
    Duplicate vertices (closer than ``merge_tolerance``) are merged, degenerate and
    duplicate faces dropped: OBJ files often split vertices along texture seams.
    Returns vertices (n, 3) float64, faces (m, 3) int64 and the counts of what was
    merged and dropped.
    """
    path = Path(path)
    if not path.is_file():
        raise MeshError(f"{path}: mesh file not found")
    if path.stat().st_size == 0:
        raise MeshError(f"{path}: mesh file is empty")
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds on garbage input
        raise MeshError(f"{path}: cannot be read as a mesh ({type(exc).__name__}: {exc})") from None
    vertices = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=np.float64)
    faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))), dtype=np.int64)
    if len(vertices) == 0 or len(faces) == 0:
        raise MeshError(f"{path}: contains no triangles ({len(vertices)} vertices, {len(faces)} faces)")
    if not np.isfinite(vertices).all():
        bad = int((~np.isfinite(vertices)).any(axis=1).sum())
        raise MeshError(f"{path}: {bad} vertices have NaN or infinite coordinates")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise MeshError(f"{path}: faces index vertices outside 0..{len(vertices) - 1}")
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    scale = float(np.ptp(vertices, axis=0).max()) or 1.0
    mesh.merge_vertices(digits_vertex=max(0, int(-np.log10(max(merge_tolerance * scale, 1e-300)))))
    degenerate = ~mesh.nondegenerate_faces(height=0)
    duplicate = ~mesh.unique_faces() & ~degenerate
    mesh.update_faces(~degenerate & ~duplicate)
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise MeshError(f"{path}: all faces are degenerate (zero area)")
    repairs = {"merged_vertices": int(len(vertices) - len(mesh.vertices)),
               "dropped_degenerate_faces": int(degenerate.sum()), "dropped_duplicate_faces": int(duplicate.sum())}
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64), repairs
