"""decompose: the object as a union of convex parts for the physics engine, as ``parts.npz``
and ``parts.ply``.

A thin runner: it reads the original ``mesh.ply``, calls
geocage.mesh.decompose.decompose_mesh (CoACD; the choices are documented there), writes
the parts (geocage.mesh.parts) and one mesh of them all, logs each part to the
recording, and puts how faithful the parts are (decomposition_stats) in its summary.
"""

from __future__ import annotations

import numpy as np

from geocage.mesh.decompose import decompose_mesh, decomposition_stats


def run(ctx) -> dict:
    import time

    from geocage.mesh.io import read_ply, write_ply
    from geocage.mesh.parts import save_parts
    from geocage.reporting import recording

    vertices, faces = read_ply(ctx.inputs["original"] / "mesh.ply")
    start = time.perf_counter()
    parts = decompose_mesh(vertices, faces, **ctx.params)
    wall = time.perf_counter() - start
    save_parts(ctx.out / "parts.npz", parts)
    merged_v = np.concatenate([v for v, _ in parts])
    offsets = np.cumsum([0] + [len(v) for v, _ in parts])[:-1]
    write_ply(ctx.out / "parts.ply", merged_v, np.concatenate([f + o for (_, f), o in zip(parts, offsets)]))
    rng = np.random.default_rng(0)
    for index, (part_v, part_f) in enumerate(parts):
        color = tuple(int(c) for c in rng.integers(60, 240, size=3))
        recording.log_mesh(ctx.rec, f"{ctx.entity}/parts/{index:03d}", part_v, part_f, color=color)
    stats = decomposition_stats(parts, vertices, faces)
    return {**{k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in stats.items()},
            "part_count": len(parts), "decompose_wall_time": wall}
