"""Generate the project's own test objects: ``dumbbells.ply`` and ``cup.ply``.

Both are built with manifold3d's exact booleans, so they come out closed, manifold
and with the intended genus:

* ``dumbbells``: two balls joined by a bar (genus 0).
* ``cup``: a thick-walled cylindrical cup with a torus-segment handle (genus 1).

The script is deterministic: rerunning it rewrites byte-identical files.
Run from the repository root::

    python data/raw/make_objects.py
"""

from __future__ import annotations

from pathlib import Path

import manifold3d as mf
import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
SEGMENTS = 72  # circular segments: smooth enough that Poisson sees round shapes


def _to_trimesh(solid: mf.Manifold) -> trimesh.Trimesh:
    mesh = solid.to_mesh()
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    return trimesh.Trimesh(vertices, faces, process=True)


def dumbbells() -> trimesh.Trimesh:
    """Two balls of radius 0.35 at x = +-0.7 on a bar of radius 0.12."""
    ball = mf.Manifold.sphere(0.35, SEGMENTS)
    bar = mf.Manifold.cylinder(1.4, 0.12, 0.12, SEGMENTS, True).rotate([0.0, 90.0, 0.0])
    solid = ball.translate([-0.7, 0.0, 0.0]) + ball.translate([0.7, 0.0, 0.0]) + bar
    return _to_trimesh(solid)


def cup() -> trimesh.Trimesh:
    """A cup 1.0 high, outer radius 0.4, walls 0.06 thick, with a ring handle."""
    outer = mf.Manifold.cylinder(1.0, 0.4, 0.4, SEGMENTS)
    inner = mf.Manifold.cylinder(1.0, 0.34, 0.34, SEGMENTS).translate([0.0, 0.0, 0.08])
    body = outer - inner
    # Handle: a torus in the xz-plane (major radius 0.25, tube radius 0.055),
    # centred outside the wall; the part inside the wall is cut away by the body.
    ring = mf.Manifold.revolve(
        mf.CrossSection.circle(0.055, 32).translate([0.25, 0.0]), 48
    ).rotate([90.0, 0.0, 0.0])
    handle = ring.translate([0.45, 0.0, 0.5]) - mf.Manifold.cylinder(1.0, 0.37, 0.37, SEGMENTS)
    return _to_trimesh(body + handle)


def main() -> None:
    for name, build in (("dumbbells", dumbbells), ("cup", cup)):
        mesh = build()
        path = HERE / f"{name}.ply"
        mesh.export(path, encoding="binary")
        print(
            f"{path.name}: {len(mesh.vertices)} vertices, {len(mesh.faces)} faces, "
            f"watertight={mesh.is_watertight}, euler={mesh.euler_number}"
        )


if __name__ == "__main__":
    main()
