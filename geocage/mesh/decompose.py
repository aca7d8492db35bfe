"""Decompose: the object as a union of convex parts, for the physics engine (paper IV-A).

Core functions only; they touch no file. The decomposition runs once per object on
the normalised original mesh (object units: bounding sphere centre 0, radius 1).
CoACD's concavity threshold is relative to the object's size, so the same parts serve
every scale: the simulation multiplies them by ``metres_per_unit``.

The paper used Ratcliff's convex decomposition with about 100 parts; CoACD
(approximate convex decomposition by collision-aware concavity, Wei et al. 2022)
cuts only where the object is concave, so it needs fewer parts for the same
fidelity (``decomposition_stats`` reports how close the union of hulls is to the
mesh).

Large meshes are first decimated (quadric edge collapse, open3d) to
``max_faces`` faces: CoACD's run time grows with the face count (the 28k-vertex
bunny takes ~100 s at full resolution, ~25-30 s at 10k faces) while the parts
still cover the original surface to within 0.003 object units.

Each part's hull is then simplified by CoACD to at most ``max_ch_vertex`` vertices:
PyBullet's sphere-hull collision test costs about 0.5 us + 0.036 us per hull vertex,
and a net of ~1000 spheres around hulls of >1000 vertices (the dumbbells' balls)
takes 30 s per 1000 steps. The simplified hulls are inscribed, so round parts shrink a
little (``decomposition_stats``' ``max_deficit``: 0.016 for the dumbbells at 128
vertices, 0.008 at 256).
"""

from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger(__name__)


def _check_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.asarray(vertices)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or not np.issubdtype(vertices.dtype, np.floating):
        raise ValueError(f"vertices must be (n, 3) float, got {vertices.shape} {vertices.dtype}")
    if faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer):
        raise ValueError(f"faces must be (m, 3) int, got {faces.shape} {faces.dtype}")
    if len(faces) == 0 or faces.min() < 0 or faces.max() >= len(vertices):
        raise ValueError(f"faces must index the {len(vertices)} vertices, got range "
                         f"[{faces.min() if len(faces) else '-'}, {faces.max() if len(faces) else '-'}]")
    return vertices.astype(np.float64), faces.astype(np.int64)


def decimate_mesh(vertices: np.ndarray, faces: np.ndarray,
                  max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric decimation to at most ``max_faces`` faces, kept only if still closed.

    Returns the input unchanged if it is small enough, or if the decimated mesh is not
    watertight (CoACD would then remesh it coarsely itself, which is worse).

    vertices : (n, 3) float ; faces : (m, 3) int -> ((n', 3) float64, (m', 3) int64)
    """
    vertices, faces = _check_mesh(vertices, faces)
    if max_faces <= 0 or len(faces) <= max_faces:
        return vertices, faces
    import open3d as o3d
    import trimesh

    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices),
                                     o3d.utility.Vector3iVector(faces.astype(np.int32)))
    mesh = mesh.simplify_quadric_decimation(int(max_faces))
    out_vertices = np.asarray(mesh.vertices, dtype=np.float64)
    out_faces = np.asarray(mesh.triangles, dtype=np.int64)
    check = trimesh.Trimesh(out_vertices, out_faces, process=False)
    if not (check.is_watertight and check.is_winding_consistent):
        log.warning("decimation to %d faces broke the mesh; CoACD gets all %d faces",
                    max_faces, len(faces))
        return vertices, faces
    return out_vertices, out_faces


def decompose_mesh(vertices: np.ndarray, faces: np.ndarray, *, threshold: float = 0.05,
                   max_convex_hull: int = -1, preprocess_mode: str = "auto",
                   preprocess_resolution: int = 50, resolution: int = 2000,
                   mcts_nodes: int = 20, mcts_iterations: int = 150, mcts_max_depth: int = 3,
                   pca: bool = False, merge: bool = True, decimate_hulls: bool = True,
                   max_ch_vertex: int = 128,
                   max_faces: int = 10000, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """Approximate convex decomposition of a closed mesh with CoACD.

    Deterministic for a fixed ``seed`` (CoACD's own generator; checked across runs and
    thread counts).

    Parameters
    ----------
    vertices : (n, 3) float
        Object vertices, object units.
    faces : (m, 3) int
        Triangles.
    threshold : float
        CoACD concavity threshold (relative to the object's size): lower = more, tighter
        parts.
    max_convex_hull : int
        Upper bound on the number of parts, -1 for none.
    preprocess_mode : {"auto", "on", "off"}
        CoACD's manifold pre-processing ("auto": only if the mesh is not manifold).
    preprocess_resolution : int
        Voxel resolution of that pre-processing.
    resolution : int
        Samples per part for the concavity estimate.
    mcts_nodes, mcts_iterations, mcts_max_depth : int
        Monte-Carlo tree search of the cutting planes.
    pca : bool
        Align parts with their principal axes before cutting.
    merge : bool
        Merge adjacent parts whose union is still within the threshold.
    decimate_hulls : bool
        Let CoACD simplify every part's hull to at most ``max_ch_vertex`` vertices
        (CoACD's ``decimate``). Without it a round part keeps >1000 hull vertices, and
        PyBullet's sphere-hull tests, linear in the hull's vertex count, dominate the
        simulation time.
    max_ch_vertex : int
        Maximal vertex count of a part's hull when ``decimate_hulls``.
    max_faces : int
        Decimate larger meshes to this many faces first (0: never).
    seed : int
        CoACD random seed.

    Returns
    -------
    list of ((k, 3) float64, (f, 3) int64)
        Vertices and faces of each convex part, object units.
    """
    import coacd

    vertices, faces = _check_mesh(vertices, faces)
    if preprocess_mode not in ("auto", "on", "off"):
        raise ValueError(f"preprocess_mode must be 'auto', 'on' or 'off', got {preprocess_mode!r}")
    vertices, faces = decimate_mesh(vertices, faces, max_faces)
    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(vertices, faces), threshold=threshold, max_convex_hull=max_convex_hull,
        preprocess_mode=preprocess_mode, preprocess_resolution=preprocess_resolution,
        resolution=resolution, mcts_nodes=mcts_nodes, mcts_iterations=mcts_iterations,
        mcts_max_depth=mcts_max_depth, pca=pca, merge=merge, decimate=decimate_hulls,
        max_ch_vertex=max_ch_vertex,
        seed=seed,
    )
    return [(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)) for v, f in parts]


def decomposition_stats(parts: list[tuple[np.ndarray, np.ndarray]], vertices: np.ndarray,
                        faces: np.ndarray, *, samples: int = 5000, seed: int = 0) -> dict:
    """How faithful the union of convex parts is to the mesh.

    Parameters
    ----------
    parts : list of ((k, 3) float, (f, 3) int)
    vertices : (n, 3) float ; faces : (m, 3) int
        The mesh that was decomposed (closed).
    samples : int
        Surface samples for the distance measures.
    seed : int
        Seed of the surface sampling.

    Returns
    -------
    dict
        ``part_count``; ``mesh_volume``; ``hull_volume`` (sum over parts, overlaps
        counted twice); ``hull_volume_ratio`` = hull_volume / mesh_volume (1 = exact,
        > 1: hulls bridge concavities); ``max_excess``: largest distance of a sampled
        hull-surface point outside the mesh (object units, how far the parts bulge out;
        what a net's clearance has to exceed); ``max_deficit``: largest distance of a
        sampled mesh-surface point outside every hull (how far the parts fall short,
        e.g. round parts whose hulls were simplified); ``uncovered_fraction``: fraction
        of sampled mesh-surface points more than 0.01 outside every hull.
    """
    import trimesh
    from scipy.spatial import ConvexHull

    vertices, faces = _check_mesh(vertices, faces)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    hulls = [trimesh.convex.convex_hull(np.asarray(v, dtype=np.float64)) for v, _ in parts]
    hull_volume = float(sum(h.volume for h in hulls))
    mesh_volume = float(abs(mesh.volume))

    # parts' surface outside the mesh: signed distance (open3d; positive outside)
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)),
                        o3d.core.Tensor(faces.astype(np.uint32)))
    areas = np.array([h.area for h in hulls])
    counts = np.maximum(1, np.round(samples * areas / areas.sum()).astype(int))
    hull_points = np.concatenate([
        trimesh.sample.sample_surface(h, int(k), seed=seed + i)[0] for i, (h, k) in enumerate(zip(hulls, counts))])
    excess = scene.compute_signed_distance(o3d.core.Tensor(hull_points.astype(np.float32))).numpy()

    # mesh surface outside the union of hulls: distance to the nearest hull surface for
    # points inside no hull (exact; inside-ness from each hull's face planes)
    surface = trimesh.sample.sample_surface(mesh, samples, seed=seed)[0]
    union = o3d.t.geometry.RaycastingScene()
    first = 0
    inside = np.zeros(len(surface), dtype=bool)
    hull_vertices, hull_faces = [], []
    for h in hulls:
        hull_vertices.append(h.vertices)
        hull_faces.append(h.faces + first)
        first += len(h.vertices)
        equations = ConvexHull(h.vertices).equations
        inside |= (surface @ equations[:, :3].T + equations[:, 3]).max(axis=1) < 0
    union.add_triangles(o3d.core.Tensor(np.concatenate(hull_vertices).astype(np.float32)),
                        o3d.core.Tensor(np.concatenate(hull_faces).astype(np.uint32)))
    deficit = union.compute_distance(o3d.core.Tensor(surface.astype(np.float32))).numpy()
    deficit = np.where(inside, 0.0, deficit)
    return {
        "part_count": len(parts),
        "mesh_volume": mesh_volume,
        "hull_volume": hull_volume,
        "hull_volume_ratio": hull_volume / mesh_volume if mesh_volume > 0 else float("nan"),
        "max_excess": float(max(excess.max(), 0.0)),
        "max_deficit": float(deficit.max()),
        "uncovered_fraction": float(np.mean(deficit > 0.01)),
    }
