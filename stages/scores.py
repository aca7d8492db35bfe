"""scores: the sphere (S^2) and circle (S^1) caging scores of every geodesic ball of a
remeshed noisy mesh, as ``scores.npz``.

A thin runner: it reads the remeshed ``mesh.ply``, calls
geocage.scores.scoring.score_mesh at radius r = pi / s (the definitions are documented
there, the rankings in geocage/scores/ranking.py), and writes the per-vertex scores, the
rankings and the best balls, with the mesh coloured by S and the best balls and path in
the recording.
"""

from __future__ import annotations

import numpy as np

from geocage.scores.scoring import best_centres, finite_or_none, score_mesh

# The libraries whose versions the stage's cache key holds, besides its code (the import


def run(ctx) -> dict:
    """Score the remeshed noisy mesh at scale s (radius r = pi / s) and keep the best balls."""
    import json

    from geocage.mesh.io import read_ply

    vertices, faces = read_ply(ctx.inputs["mesh"] / "mesh.ply")
    radius = float(np.pi / ctx.params["scale"])
    params = ctx.params
    result = score_mesh(vertices, faces, radius, geodesic=params["geodesic"], winding=params["winding"],
                        hop_distance=params["hop_distance"], ranking=params["ranking"],
                        min_ring_edges=params["min_ring_edges"], slip_cone=params["slip_cone"])
    top = ctx.params["top"]
    sphere_rank, circle_rank = result.best_sphere(top), result.best_circle(top)
    p_sphere, p_circle = best_centres(result)
    if len(sphere_rank) == 0:
        ctx.warn("no centre is eligible for S2 (all concave or bending toward the hand); "
                 "the S2 centre is the best of all vertices")
        sphere_rank = np.array([p_sphere])
    arrays = _arrays(result, sphere_rank, circle_rank, p_sphere, p_circle)
    with open(ctx.out / "scores.npz", "wb") as handle:
        np.savez(handle, **{k: np.asarray(v) for k, v in arrays.items()})
    _record(ctx, vertices, faces, result, sphere_rank, circle_rank, p_circle)
    total = float(result.gauss_curvature.sum())
    genus = json.loads((ctx.inputs["mesh"] / "meta.json").read_text())["summary"].get("genus")
    return {
        "radius": radius, "mean_edge_length": float(result.mean_edge_length),
        "vertices": int(len(vertices)),
        "best_sphere_vertex": p_sphere, "best_sphere_score": float(result.sphere_score[p_sphere]),
        "best_sphere_score_pi": float(result.sphere_score[p_sphere] / np.pi),
        "best_circle_vertex": p_circle, "best_winding": float(result.winding[p_circle]),
        "best_winding_pi": float(result.winding[p_circle] / np.pi),
        "best_winding_paper_pi": float(result.winding_paper.max() / np.pi),
        "circle_closed": result.path_closed(p_circle), "circle_perimeter": result.ring_perimeter(p_circle),
        "circle_non_separating": bool(result.closed_non_separating[p_circle]),
        "circle_slip_margin": finite_or_none(result.slip_margin(p_circle)) if params["ranking"] == "holdable"
        else None,
        "total_curvature_pi": total / np.pi, "genus": genus, "concave_fraction": float(result.concave.mean()),
        "sphere_ball_size": int(len(arrays["sphere_ball"])), "circle_path_length": int(len(arrays["circle_path"])),
        "details": result.summary(),
    }


def _arrays(result, sphere_rank, circle_rank, p_sphere: int, p_circle: int) -> dict:
    """The contents of scores.npz: per-vertex scores and flags (n,), the rankings (k,)
    int64, and the best S^2 and S^1 centres' balls, path, axes and centres."""
    return {
        "gauss_curvature": result.gauss_curvature, "sphere_score": result.sphere_score,
        "winding": result.winding, "winding_endpoints": result.winding_endpoints,
        "winding_swept": result.winding_swept, "winding_paper": result.winding_paper,
        "closed_non_separating": result.closed_non_separating, "bends_toward_hand": result.bends_toward_hand,
        "concave": result.concave, "ball_sizes": result.ball_sizes,
        "normals": result.normals, "sphere_ranking": sphere_rank, "circle_ranking": circle_rank,
        "sphere_ball": result.ball(p_sphere), "circle_ball": result.ball(p_circle),
        "circle_path": result.path(p_circle), "circle_axis": result.axis(p_circle),
        "circle_centre": result.centre(p_circle), "circle_ring_centre": result.ring_centre(p_circle),
        "sphere_axis": result.axis(p_sphere),
        "sphere_centre": result.centre(p_sphere),
    }


def _record(ctx, vertices, faces, result, sphere_rank, circle_rank, p_circle: int) -> None:
    """Log the mesh coloured by S, both scores per vertex, the best balls and the best S^1
    path to the stage's recording."""
    from geocage.reporting import recording

    base = ctx.entity  # the mesh once, S as colours and both scores as per-vertex values; balls as subsets
    recording.log_mesh(ctx.rec, f"{base}/sphere_score", vertices, faces,
                       colors=recording.scalar_colors(result.sphere_score))
    ctx.rec.log(f"{base}/sphere_score", recording.rr.AnyValues(S=result.sphere_score, W=result.winding))
    ctx.rec.log(f"{base}/winding", recording.rr.Points3D(vertices.astype(np.float32), radii=0.004,
                                                         colors=recording.scalar_colors(result.winding)))
    recording.log_text(ctx.rec, f"{base}/legend", "colours blue -> white -> red from min to max: S in "
                       f"[{result.sphere_score.min() / np.pi:.3f}, {result.sphere_score.max() / np.pi:.3f}] pi "
                       f"(sphere_score), W in [{result.winding.min() / np.pi:.3f}, {result.winding.max() / np.pi:.3f}]"
                       " pi (winding); per-vertex values in sphere_score's S and W")
    for cage, ranking in (("S2", sphere_rank), ("S1", circle_rank)):
        for rank, p in enumerate(ranking):
            ball = result.ball(int(p))
            ctx.rec.log(f"{base}/best_{cage}/{rank + 1}", recording.rr.Points3D(
                vertices[ball].astype(np.float32), radii=0.008, colors=[(220, 60, 60) if rank == 0 else (240, 170, 120)]),
                recording.rr.AnyValues(vertex_index=np.asarray(ball, dtype=np.int64)))
    path = vertices[result.path(p_circle)]
    if result.path_closed(p_circle) and len(path):
        path = np.vstack([path, path[:1]])
    ctx.rec.log(f"{base}/best_S1/path", recording.rr.LineStrips3D([path.astype(np.float32)],
                                                               colors=[(40, 90, 230)], radii=0.006))
