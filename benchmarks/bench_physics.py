"""Wall time of the physics core on the four paper objects.

For each object (normalised to bounding-sphere radius 1):

* one convex decomposition (``geocage.mesh.decompose.decompose_mesh``, default parameters);
* one caging test of 1000 steps (``geocage.sim.shake.verify_grasp``) at scales 1 and 8,
  with a net of points over a plausible ball: the vertices of the object decimated to
  ~1000 vertices within Euclidean distance pi / s of its top-most vertex (at scale 1
  that is the whole object, a closed net), spheres of radius 0.5, offset 2 and
  clearance 0.2 mean edge lengths, clearance measured to mesh and convex parts.

Writes ``benchmarks/results/bench_physics.csv`` and prints the machine. Run from the
repository root::

    python benchmarks/bench_physics.py            # all four objects, ~3 minutes
    python benchmarks/bench_physics.py cup cow     # a subset
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import trimesh
from machine import describe, write_rows

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from geocage.grasp.net import net_of_points  # noqa: E402
from geocage.mesh.decompose import decimate_mesh, decompose_mesh, decomposition_stats  # noqa: E402
from geocage.sim.shake import verify_grasp  # noqa: E402

SAMPLES = ROOT / ".venv/lib/python3.11/site-packages/pymeshlab/tests/sample_meshes"
OBJECTS = {
    "bunny": SAMPLES / "bunny.obj",
    "cow": SAMPLES / "cow.obj",  # the pony's stand-in
    "dumbbells": ROOT / "data/raw/dumbbells.ply",
    "cup": ROOT / "data/raw/cup.ply",
}
FINGER_LENGTH = 0.155  # m, Schunk SDH
SCALES = (1, 8)
NET_VERTICES = 1000
SPHERE_RADIUS, OFFSET, CLEARANCE = 0.5, 2.0, 0.2  # mean edge lengths
RESULTS = ROOT / "benchmarks" / "results" / "bench_physics.csv"


def load_normalised(path: Path) -> tuple[np.ndarray, np.ndarray]:
    mesh = trimesh.load(path, force="mesh", process=True)
    centre, radius = trimesh.nsphere.minimum_nsphere(mesh.vertices)
    return (np.asarray(mesh.vertices) - centre) / radius, np.asarray(mesh.faces, dtype=np.int64)


def ball_points(vertices: np.ndarray, faces: np.ndarray, scale: float) -> tuple[np.ndarray, float]:
    """Vertices of a ~1000-vertex version within pi/s of the top-most one, and the
    mean edge length of that version."""
    small_v, small_f = decimate_mesh(vertices, faces, 2 * NET_VERTICES)
    edges = trimesh.Trimesh(small_v, small_f, process=False).edges_unique_length
    top = small_v[np.argmax(small_v[:, 2])]
    inside = np.linalg.norm(small_v - top, axis=1) <= np.pi / scale
    return small_v[inside], float(edges.mean())


def main(names: list[str]) -> None:
    print(f"machine: {describe()}")
    rows = []
    started = time.perf_counter()
    for name in names:
        vertices, faces = load_normalised(OBJECTS[name])
        t = time.perf_counter()
        parts = decompose_mesh(vertices, faces)
        decompose_time = time.perf_counter() - t
        stats = decomposition_stats(parts, vertices, faces)
        print(f"{name:10s} decompose  {len(vertices):6d} verts -> {len(parts):3d} parts "
              f"in {decompose_time:6.1f} s, hull/mesh volume {stats['hull_volume_ratio']:.3f}, "
              f"max excess {stats['max_excess']:.4f}, max deficit {stats['max_deficit']:.4f}",
              flush=True)
        rows.append({"object": name, "task": "decompose", "scale": "", "vertices": len(vertices),
                     "parts": len(parts), "spheres": "", "wall_time_s": round(decompose_time, 3),
                     "hull_volume_ratio": round(stats["hull_volume_ratio"], 4),
                     "max_excess": round(stats["max_excess"], 5),
                     "max_deficit": round(stats["max_deficit"], 5), "passed": "", "fell": "",
                     "contact_steps": "", "steps": ""})
        for scale in SCALES:
            points, edge = ball_points(vertices, faces, scale)
            t = time.perf_counter()
            centres, radii = net_of_points(vertices, faces, points, sphere_radius=SPHERE_RADIUS * edge,
                                           offset=OFFSET * edge, clearance=CLEARANCE * edge,
                                           parts=parts)
            net_time = time.perf_counter() - t
            result = verify_grasp(parts, (centres, radii), scale * FINGER_LENGTH / np.pi, seed=0)
            print(f"{name:10s} verify s={scale}  {len(centres):4d} spheres (net {net_time:4.1f} s), "
                  f"{result['steps']} steps in {result['wall_time']:5.2f} s: passed={result['passed']} "
                  f"fell={result['fell']} contact_steps={result['contact_steps']}", flush=True)
            rows.append({"object": name, "task": "verify", "scale": scale, "vertices": len(vertices),
                         "parts": len(parts), "spheres": len(centres),
                         "wall_time_s": round(result["wall_time"], 3), "hull_volume_ratio": "",
                         "max_excess": "", "max_deficit": "", "passed": result["passed"],
                         "fell": result["fell"],
                         "contact_steps": result["contact_steps"], "steps": result["steps"]})
            rows.append({"object": name, "task": "net_of_points", "scale": scale,
                         "vertices": len(vertices), "parts": "", "spheres": len(centres),
                         "wall_time_s": round(net_time, 3), "hull_volume_ratio": "",
                         "max_excess": "", "max_deficit": "", "passed": "", "fell": "",
                         "contact_steps": "",
                         "steps": ""})
    write_rows(RESULTS, rows, lineterminator="\r\n")
    print(f"total {time.perf_counter() - started:.0f} s; wrote {RESULTS.relative_to(ROOT)}")


if __name__ == "__main__":
    main(sys.argv[1:] or list(OBJECTS))
