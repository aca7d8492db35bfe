"""Isotropic remeshing: an almost equilateral mesh of about ``target_vertices`` vertices.

gpytoolbox's ``remesh_botsch`` (Botsch & Kobbelt's split / collapse / flip / tangential
relaxation, projected back onto the input) reaches edge lengths within 30 % of the
mean on 99 % of the edges on our smooth objects; it is the remesher we measured best
(docs/setup.md, the libraries and why). The vertex count of a closed surface of area A remeshed at edge
length h is about 2A / (sqrt(3) h^2), so h starts there and is corrected by
sqrt(n / target) until the count is within ``tolerance``.

Large Poisson outputs are first decimated with MeshLab's topology-preserving quadric
edge collapse, which makes remeshing several times faster and changes nothing that
survives remeshing.
"""

from __future__ import annotations

import numpy as np

EDGE_LENGTH_CALIBRATION = 0.95


class RemeshError(RuntimeError):
    pass


def decimate(vertices: np.ndarray, faces: np.ndarray, target_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse to about ``target_faces`` faces, keeping the topology."""
    import pymeshlab

    from geocage.sysdeps import meshlab_filter

    meshset = pymeshlab.MeshSet()
    meshset.add_mesh(pymeshlab.Mesh(vertex_matrix=vertices, face_matrix=faces))
    meshlab_filter(meshset, "meshing_decimation_quadric_edge_collapse")(
        targetfacenum=int(target_faces), preservetopology=True, preservenormal=True, qualitythr=0.5,
        optimalplacement=True, autoclean=True)
    mesh = meshset.current_mesh()
    return np.asarray(mesh.vertex_matrix(), dtype=np.float64), np.asarray(mesh.face_matrix(), dtype=np.int64)


def isotropic_remesh(vertices: np.ndarray, faces: np.ndarray, *, target_vertices: int = 1000,
                     tolerance: float = 0.02, iterations: int = 20, max_attempts: int = 8,
                     predecimate_faces: int = 20000) -> tuple[np.ndarray, np.ndarray, dict]:
    """Remesh a closed surface to ``target_vertices`` (+- tolerance) near-equilateral vertices.

    vertices : (n, 3) float ; faces : (m, 3) int. Returns (v, 3) float64, (f, 3) int64
    and a dict with the attempts made. Raises RemeshError if the count is not reached."""
    import gpytoolbox

    if predecimate_faces and len(faces) > predecimate_faces:
        vertices, faces = decimate(vertices, faces, predecimate_faces)
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    # remesh_botsch lands about 10 % below the equilateral estimate; start 5 % shorter.
    h = EDGE_LENGTH_CALIBRATION * np.sqrt(2.0 * area / (np.sqrt(3.0) * target_vertices))
    v_in = np.ascontiguousarray(vertices, dtype=np.float64)
    f_in = np.ascontiguousarray(faces, dtype=np.int32)
    best = None
    for attempt in range(1, max_attempts + 1):
        out_v, out_f = gpytoolbox.remesh_botsch(v_in, f_in, i=iterations, h=float(h), project=True)
        count = len(out_v)
        error = abs(count - target_vertices) / target_vertices
        if best is None or error < best[0]:
            best = (error, out_v, out_f, attempt, h)
        if error <= tolerance:
            break
        h *= np.sqrt(count / target_vertices)
    error, out_v, out_f, attempt, h = best
    if error > tolerance:
        raise RemeshError(f"could not reach {target_vertices} vertices within {tolerance:.0%} in "
                          f"{max_attempts} attempts (closest: {len(out_v)})")
    return (np.asarray(out_v, dtype=np.float64), np.asarray(out_f, dtype=np.int64),
            {"attempts": attempt, "target_edge_length": float(h)})
