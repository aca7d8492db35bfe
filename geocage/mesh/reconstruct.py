"""Surface reconstruction: a closed, manifold surface from the noisy point cloud.

1. Normals. ``normals: carried`` (the default): the points keep the normals of the
   surface they were sampled from (what MeshLab keeps when faces are removed, and very
   likely what the paper's Poisson step saw). ``normals: estimate``: open3d estimates
   them from k nearest neighbours and orients them consistently (tangent-plane
   propagation). Propagation fixes orientation only up to a global sign, so the sign is
   chosen by the extreme points: the points farthest along +-x, +-y, +-z lie on the
   convex hull, where the outward normal must point outwards. What each choice does to
   the genus of thin objects: docs/measured-figures.md ("Normals for Poisson, and the
   pony").
2. Screened Poisson reconstruction (MeshLab's, through pymeshlab: the tool the paper
   used), single-threaded so that the result is deterministic.
3. Only the largest connected component is kept (Poisson leaves small blobs), then the
   result is checked: closed and edge-manifold, else repaired with MeshLab's
   non-manifold repairs and checked again, else the task fails loudly; a surface that
   comes out inside out (negative volume) is turned outward.
"""

from __future__ import annotations

import numpy as np

from geocage.mesh.io import topology


class ReconstructionError(RuntimeError):
    pass


def estimate_normals(points: np.ndarray, k_normal: int = 20, k_orient: int = 15) -> np.ndarray:
    """Outward unit normals of a point cloud sampled from a closed surface, (n, 3)."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64)))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(k_normal))
    cloud.orient_normals_consistent_tangent_plane(k_orient)
    normals = np.asarray(cloud.normals).copy()
    return normals if outward_vote(points, normals) >= 0 else -normals


def outward_vote(points: np.ndarray, normals: np.ndarray, fraction: float = 0.005) -> float:
    """Mean of sign(n . d) over the points most extreme along the six axis directions d.

    +1: all extreme normals point outwards; -1: all point inwards."""
    count = max(1, int(fraction * len(points)))
    votes = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            direction = np.zeros(3)
            direction[axis] = sign
            extreme = np.argsort(points @ direction)[-count:]
            votes.append(np.sign(normals[extreme] @ direction))
    return float(np.concatenate(votes).mean())


def screened_poisson(points: np.ndarray, normals: np.ndarray, depth: int = 8, point_weight: float = 4.0,
                     samples_per_node: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    """MeshLab's screened Poisson surface, (v, 3) float64 and (f, 3) int64."""
    import pymeshlab

    from geocage.sysdeps import meshlab_filter

    meshset = pymeshlab.MeshSet()
    meshset.add_mesh(pymeshlab.Mesh(vertex_matrix=np.asarray(points, dtype=np.float64),
                                    v_normals_matrix=np.asarray(normals, dtype=np.float64)))
    meshlab_filter(meshset, "generate_surface_reconstruction_screened_poisson")(
        depth=depth, pointweight=point_weight, samplespernode=samples_per_node, preclean=False, threads=1)
    mesh = meshset.current_mesh()
    return np.asarray(mesh.vertex_matrix(), dtype=np.float64), np.asarray(mesh.face_matrix(), dtype=np.int64)


def largest_component(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Keep the connected component with the most faces; returns (v, f, components dropped)."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    parts = trimesh.graph.connected_components(mesh.face_adjacency, nodes=np.arange(len(faces)))
    if len(parts) <= 1:
        return vertices, faces, 0
    keep = max(parts, key=len)
    used, inverse = np.unique(faces[keep], return_inverse=True)
    return vertices[used], inverse.reshape(-1, 3), len(parts) - 1


def repair_manifold(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MeshLab's non-manifold edge and vertex repairs, then hole closing."""
    import pymeshlab

    from geocage.sysdeps import meshlab_filter

    meshset = pymeshlab.MeshSet()
    meshset.add_mesh(pymeshlab.Mesh(vertex_matrix=vertices, face_matrix=faces))
    meshlab_filter(meshset, "meshing_repair_non_manifold_edges")()
    meshlab_filter(meshset, "meshing_repair_non_manifold_vertices")()
    meshlab_filter(meshset, "meshing_close_holes")()
    mesh = meshset.current_mesh()
    return np.asarray(mesh.vertex_matrix(), dtype=np.float64), np.asarray(mesh.face_matrix(), dtype=np.int64)


def reconstruct_surface(points: np.ndarray, carried_normals: np.ndarray | None = None, *,
                        normals: str = "carried", depth: int = 8, point_weight: float = 4.0,
                        samples_per_node: float = 1.5, normal_neighbours: int = 20,
                        orient_neighbours: int = 15) -> tuple[np.ndarray, np.ndarray, dict]:
    """Closed manifold triangle mesh from a noisy point cloud (n, 3).

    ``normals="carried"`` uses ``carried_normals`` (n, 3); ``"estimate"`` estimates
    normals from the points. Returns vertices (v, 3) float64, faces (f, 3) int64 and a
    dict of what was done. Raises ReconstructionError when no closed manifold surface
    can be made."""
    if normals == "carried":
        if carried_normals is None or len(carried_normals) != len(points):
            raise ReconstructionError("normals: carried, but the point cloud has no normals")
        point_normals = np.asarray(carried_normals, dtype=np.float64)
    else:
        point_normals = estimate_normals(points, normal_neighbours, orient_neighbours)
    vertices, faces = screened_poisson(points, point_normals, depth, point_weight, samples_per_node)
    if len(faces) == 0:
        raise ReconstructionError("screened Poisson returned an empty mesh")
    vertices, faces, dropped = largest_component(vertices, faces)
    info = {"normals": normals, "normal_vote": outward_vote(points, point_normals), "poisson_components_dropped": dropped,
            "repaired": False}
    topo = topology(vertices, faces)
    if not topo.closed_manifold:
        vertices, faces = repair_manifold(vertices, faces)
        vertices, faces, _ = largest_component(vertices, faces)
        info["repaired"] = True
        topo = topology(vertices, faces)
        if not topo.closed_manifold:
            raise ReconstructionError(
                f"reconstruction is not a closed manifold even after repair ({topo.boundary_edges} boundary "
                f"edges, {topo.nonmanifold_edges} non-manifold edges)")
    if _signed_volume(vertices, faces) < 0:  # inside out: normals were flipped as a whole
        faces = faces[:, ::-1]
        info["flipped"] = True
    return vertices, faces, {**info, **topo.as_dict()}


def _signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    tri = vertices[faces]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)
