"""candidate: one centre to grasp other than a scores task's best, as a scores-like ``scores.npz``.

A thin runner (``synthesize.rankings`` / ``synthesize.candidates``; the rankings and the rule
for k distinct candidates are documented in geocage/scores/candidates.py): it reads the
remeshed ``mesh.ply``, scores it at radius r = pi / s as the scores stage does, orders the
vertices by the task's ranking (``paper``, ``holdable``, ``random``, ``random_holdable``,
``local``), takes the ``rank``-th distinct candidate and writes what synthesize reads of a
scores artefact for that centre, both cages' keys alike: the centre first in
``sphere_ranking`` / ``circle_ranking``, its ball, path, axis, centre and ring centre at r.
"""

from __future__ import annotations

import numpy as np

from geocage.scores import candidates
from geocage.scores.scoring import finite_or_none, score_mesh


def centre_order(result, vertices: np.ndarray, faces: np.ndarray, ranking: str, cage: str, seed: int,
                 params: dict) -> np.ndarray:
    """The vertices in ``ranking``'s order for ``cage``, best first (geocage/scores/candidates.py)."""
    if ranking in candidates.SCORED:
        return result.best_sphere() if cage == "S2" else result.best_circle()
    if ranking == "random":
        return candidates.random_order(result.n_vertices, seed)
    if ranking == "random_holdable":
        return candidates.random_eligible_order(~result.concave & ~result.bends_toward_hand, seed)
    return candidates.local_order(vertices, faces, cage, winding=params["winding"],
                                  min_ring_edges=params["min_ring_edges"], slip_cone=params["slip_cone"])


def run(ctx) -> dict:
    from geocage.mesh.io import read_ply

    label, params = ctx.label, ctx.params
    ranking, rank, cage = params["ranking"], int(params["rank"]), label["cage"]
    vertices, faces = read_ply(ctx.inputs["mesh"] / "mesh.ply")
    radius = float(np.pi / params["scale"])
    result = score_mesh(vertices, faces, radius, geodesic=params["geodesic"], winding=params["winding"],
                        hop_distance=params["hop_distance"],
                        ranking=ranking if ranking in candidates.SCORED else "holdable",
                        min_ring_edges=params["min_ring_edges"], slip_cone=params["slip_cone"])
    order = centre_order(result, vertices, faces, ranking, cage, params["seed"], params)
    if len(order) == 0:
        ctx.warn(f"no centre is eligible for {ranking}: the centre is drawn from all vertices")
        order = candidates.random_order(result.n_vertices, params["seed"])
    chosen = candidates.distinct_candidates(order, rank, result.n_vertices, candidates.mesh_edges(result.faces),
                                            result.max_hops if result.max_hops is not None else 0)
    if len(chosen) < rank:
        raise ValueError(f"{ranking} has {len(chosen)} distinct centres on this mesh, fewer than rank {rank}")
    p = int(chosen[rank - 1])
    arrays = {"sphere_ranking": np.array([p]), "circle_ranking": np.array([p]), "sphere_ball": result.ball(p),
              "circle_ball": result.ball(p), "circle_path": result.path(p), "sphere_axis": result.axis(p),
              "circle_axis": result.axis(p), "sphere_centre": result.centre(p), "circle_centre": result.centre(p),
              "circle_ring_centre": result.ring_centre(p), "candidates": chosen}
    with open(ctx.out / "scores.npz", "wb") as handle:
        np.savez(handle, **{k: np.asarray(v) for k, v in arrays.items()})
    from geocage.reporting import recording

    recording.log_points(ctx.rec, f"{ctx.entity}/ball", vertices[result.ball(p)])
    return {"mean_edge_length": float(result.mean_edge_length), "vertex": p, "ranking": ranking, "rank": rank,
            "sphere_score_pi": float(result.sphere_score[p] / np.pi), "winding_pi": float(result.winding[p] / np.pi),
            "slip_margin": finite_or_none(result.slip_margin(p)) if ranking == "holdable" else None,
            "ball_size": int(len(result.ball(p))), "candidates": [int(c) for c in chosen]}
