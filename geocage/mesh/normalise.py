"""Normalising an object, the ``load`` stage's last step: rotated as asked and moved so
that its minimal bounding sphere has centre 0 and radius R_b = 1 (object units). Every
later geometry stage works in these units; the simulation scales them to metres, so the
file's own unit (millimetres, metres) does not matter.

Before that, ``load`` repairs meshes as people have them (geocage/mesh/io.py as it reads
the file, then geocage/mesh/objects.py), each repair with a warning that says what was
done: vertices split at texture (UV) seams are welded by position, zero-area and
duplicate faces dropped, inconsistent face winding made consistent, inside-out parts
turned outward, holes closed, and closed components that overlap joined into their
union; components that stay apart are kept (the reconstruction of each noisy sample
keeps its largest part).
"""

from __future__ import annotations

import numpy as np
import trimesh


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
