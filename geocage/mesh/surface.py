"""Nearest points on a triangle mesh, and their normals (object units).

Queries use open3d's RaycastingScene (trimesh's proximity needs rtree, which the
project does not install) to find the nearest triangle, then recompute the point on
that triangle in float64; the normal there is the angle-weighted pseudo-normal of the
face, edge or vertex the point lies on. :class:`ConvexUnionQuery` answers the same
for a union of convex parts.
"""

from __future__ import annotations

import numpy as np


def _check_mesh(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.asarray(vertices)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"object_vertices must be (n, 3) float, got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer):
        raise ValueError(f"object_faces must be (m, 3) int, got {faces.shape} {faces.dtype}")
    if len(faces) == 0 or faces.min() < 0 or faces.max() >= len(vertices):
        raise ValueError(f"object_faces must index the {len(vertices)} vertices")
    return vertices.astype(np.float64), faces.astype(np.int64)


def check_points(points, name="points") -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"{name} must be (n, 3) float, got {points.shape}")
    return points


def closest_point_on_triangles(points: np.ndarray, a: np.ndarray, b: np.ndarray,
                               c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of triangle (a_i, b_i, c_i) to points_i, vectorised (Ericson 5.1.5).

    points, a, b, c : (n, 3) float -> closest (n, 3) float, barycentric (n, 3) float
    (weights of a, b, c).
    """
    ab, ac, ap = b - a, c - a, points - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = points - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = points - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2

    with np.errstate(divide="ignore", invalid="ignore"):
        # interior (default)
        denom = va + vb + vc
        v = vb / denom
        w = vc / denom
        u = 1.0 - v - w
        bary = np.stack([u, v, w], axis=1)

        def assign(mask, values):
            bary[mask] = values[mask] if values.ndim == 2 else values

        # Ericson's regions are tested in the order A, B, AB, C, AC, BC, interior; the
        # first that matches wins, so they are written here in reverse (last write wins)
        mask = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)  # edge BC
        wbc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        assign(mask, np.stack([np.zeros_like(wbc), 1 - wbc, wbc], axis=1))
        mask = (vb <= 0) & (d2 >= 0) & (d6 <= 0)  # edge AC
        wac = d2 / (d2 - d6)
        assign(mask, np.stack([1 - wac, np.zeros_like(wac), wac], axis=1))
        assign((d6 >= 0) & (d5 <= d6), np.array([0.0, 0.0, 1.0]))  # vertex C
        mask = (vc <= 0) & (d1 >= 0) & (d3 <= 0)  # edge AB
        vab = d1 / (d1 - d3)
        assign(mask, np.stack([1 - vab, vab, np.zeros_like(vab)], axis=1))
        assign((d3 >= 0) & (d4 <= d3), np.array([0.0, 1.0, 0.0]))  # vertex B
        assign((d1 <= 0) & (d2 <= 0), np.array([1.0, 0.0, 0.0]))  # vertex A
    bary = np.nan_to_num(bary, nan=1.0 / 3.0)  # degenerate triangles
    closest = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c
    return closest, bary


class SurfaceQuery:
    """Nearest points, normals and signed distances on one closed mesh.

    A class because building the acceleration structure is the costly part; the
    queries are vectorised over points.

    The normal at a nearest point is the angle-weighted pseudo-normal of the feature
    it lies on (Baerentzen & Aanaes 2005): the face normal inside a triangle, the mean
    of the two face normals on an edge, the angle-weighted vertex normal at a vertex.
    Unlike interpolated vertex normals it is right on large flat faces (CSG meshes
    have long thin triangles across their caps).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
        A closed, consistently oriented mesh (inside / outside is decided by ray
        parity, the normals are flipped if the mesh is oriented inwards).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self._init_scene(*_check_mesh(vertices, faces))

    def _init_scene(self, vertices: np.ndarray, faces: np.ndarray, normals: bool = True) -> None:
        import open3d as o3d
        import trimesh

        self.vertices, self.faces = vertices, faces
        self.face_normals = None
        if normals:
            mesh = trimesh.Trimesh(self.vertices, self.faces, process=False)
            sign = -1.0 if mesh.volume < 0 else 1.0
            self.face_normals = sign * np.asarray(mesh.face_normals, dtype=np.float64)
            self.vertex_normals = sign * np.asarray(mesh.vertex_normals, dtype=np.float64)
            # one row per (face, edge k) with edge k opposite corner k: BC, CA, AB
            unique = np.asarray(mesh.faces_unique_edges)  # columns: edges 01, 12, 20
            self._face_edges = unique[:, [1, 2, 0]]
            edge_sum = np.zeros((len(mesh.edges_unique), 3))
            np.add.at(edge_sum, unique.ravel(), np.repeat(self.face_normals, 3, axis=0))
            self._edge_normals = edge_sum / np.maximum(
                np.linalg.norm(edge_sum, axis=1, keepdims=True), 1e-300)
        self._o3c = o3d.core
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(o3d.core.Tensor(self.vertices.astype(np.float32)),
                                  o3d.core.Tensor(self.faces.astype(np.uint32)))

    def _pseudo_normals(self, face_ids: np.ndarray, bary: np.ndarray) -> np.ndarray:
        normals = self.face_normals[face_ids].copy()
        zero = bary <= 1e-12
        count = zero.sum(axis=1)
        on_edge = np.flatnonzero(count == 1)
        if len(on_edge):
            corner = np.argmax(zero[on_edge], axis=1)  # the edge opposite this corner
            normals[on_edge] = self._edge_normals[self._face_edges[face_ids[on_edge], corner]]
        at_vertex = np.flatnonzero(count == 2)
        if len(at_vertex):
            corner = np.argmax(~zero[at_vertex], axis=1)
            normals[at_vertex] = self.vertex_normals[self.faces[face_ids[at_vertex], corner]]
        return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)

    def _tensor(self, points: np.ndarray):
        return self._o3c.Tensor(np.ascontiguousarray(points, dtype=np.float32))

    def closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest surface point, its outward unit (pseudo-)normal and the distance.

        points : (n, 3) float -> closest (n, 3), normals (n, 3), distances (n,)
        """
        points = check_points(points)
        if len(points) == 0:
            return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
        answer = self._scene.compute_closest_points(self._tensor(points), nthreads=1)
        face_ids = answer["primitive_ids"].numpy().astype(np.int64)
        triangles = self.faces[face_ids]
        a, b, c = (self.vertices[triangles[:, k]] for k in range(3))
        closest, bary = closest_point_on_triangles(points, a, b, c)
        distance = np.linalg.norm(points - closest, axis=1)
        if self.face_normals is None:
            return closest, None, distance
        return closest, self._pseudo_normals(face_ids, bary), distance

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance to the surface, negative inside. points : (n, 3) -> (n,)"""
        points = check_points(points)
        if len(points) == 0:
            return np.zeros(0)
        _, _, distance = self.closest(points)
        inside = self._scene.compute_occupancy(self._tensor(points), nthreads=1).numpy() > 0.5
        return np.where(inside, -distance, distance)


class ConvexUnionQuery:
    """Signed distance to a union of convex parts (negative inside any part).

    Outside every part, the distance to the union is the distance to the nearest
    part surface (open3d over all hull triangles, float64 on the nearest triangle);
    inside is decided exactly by each hull's face planes.

    Parameters
    ----------
    parts : list of ((k, 3) float, (f, 3) int)
        Convex parts (faces ignored: each part's convex hull is used).
    """

    def __init__(self, parts):
        from scipy.spatial import ConvexHull

        vertices, faces, planes, first = [], [], [], 0
        for part_vertices, _ in parts:
            hull = ConvexHull(np.asarray(part_vertices, dtype=np.float64))
            vertices.append(hull.points)
            faces.append(hull.simplices + first)
            planes.append((hull.points.min(axis=0), hull.points.max(axis=0), hull.equations))
            first += len(hull.points)
        if not vertices:
            raise ValueError("parts must hold at least one convex part, got none")
        self._surface = SurfaceQuery.__new__(SurfaceQuery)
        self._surface._init_scene(np.concatenate(vertices), np.concatenate(faces), normals=False)
        self._planes = planes

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """points : (n, 3) float -> (n,) float, negative inside a part."""
        points = check_points(points)
        _, _, distance = self._surface.closest(points)
        inside = np.zeros(len(points), dtype=bool)
        for low, high, equations in self._planes:
            candidates = np.flatnonzero(np.all((points >= low) & (points <= high), axis=1))
            if len(candidates):
                local = points[candidates]
                inside[candidates[(local @ equations[:, :3].T + equations[:, 3]).max(axis=1) < 0]] = True
        return np.where(inside, -distance, distance)


_QUERIES: dict[str, SurfaceQuery] = {}


def surface_query(vertices: np.ndarray, faces: np.ndarray) -> SurfaceQuery:
    """A :class:`SurfaceQuery` of the mesh, kept for the next call with the same mesh (a
    worker places every hand of an object on the same original mesh; queries do not
    change it). At most 8 meshes are kept."""
    from geocage.digest import array_digest

    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    key = array_digest(vertices, faces)
    if key not in _QUERIES:
        if len(_QUERIES) >= 8:
            _QUERIES.pop(next(iter(_QUERIES)))
        _QUERIES[key] = SurfaceQuery(vertices, faces)
    return _QUERIES[key]


def closest_surface_points(object_vertices: np.ndarray, object_faces: np.ndarray,
                           points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One-shot :meth:`SurfaceQuery.closest`: nearest points (n, 3), outward unit
    normals (n, 3) and distances (n,) of ``points`` (n, 3) on the mesh."""
    return surface_query(object_vertices, object_faces).closest(points)
