"""Which centres a robot may try: baseline rankings beside the scores' own, and k distinct candidates.

A ranking is an order of a mesh's vertices, best centre first. Besides the scores' own
(``paper`` and ``holdable``: :meth:`geocage.scores.scoring.ScoreResult.best_sphere` and
``best_circle``), three baselines tell the value of the scores from that of an easy object:

* ``random``: every vertex in an order drawn from a seed (the pipeline seeds it from the
  cell: object, sample, scale and cage, so every hand of a cell gets the same centre and
  a rerun the same order);
* ``random_holdable``: the centres ``holdable``'s rules accept (not concave, the ball not
  bending toward the hand: :meth:`~geocage.scores.scoring.ScoreResult.sphere_eligible`
  under ``holdable``), in a seeded order: what the reachability rules are worth without
  the scores;
* ``local``: the paper's S (S²) or W (S¹) of the smallest ball, the one-ring
  neighbourhood (hop radius 1), instead of the ball of radius r = F_l: what a local,
  contact-level curvature heuristic would pick; it measures what the ball's size buys.

The ball, ring and hand placement at a centre are those of radius r whatever the
ranking: only the order changes.

**k candidates** (:func:`distinct_candidates`): candidate 1 is the ranking's first centre;
candidate i the first centre in the ranking's order whose hop distance to every earlier
candidate is at least ``min(2 h + 1, ceil(D / 2))``, where h is the balls' hop radius
(``2 h + 1`` hops apart, two hop balls share no vertex) and D the largest hop distance
from the earlier candidates that the mesh has (where no centre is that far, as at scale 1
where every ball is the whole object, the candidates are still at least half the
largest possible separation apart: distinct places, not neighbouring vertices of one).
"""

from __future__ import annotations

import numpy as np

RANKINGS = ("paper", "holdable", "random", "random_holdable", "local")
SCORED = ("paper", "holdable")  # the scores stage's own rankings


def random_order(count: int, seed: int) -> np.ndarray:
    """All ``count`` vertices in an order drawn from ``seed``: (count,) int64."""
    if count < 1:
        raise ValueError(f"a mesh of {count} vertices has no centre to draw")
    return np.random.default_rng(seed).permutation(count).astype(np.int64)


def random_eligible_order(eligible: np.ndarray, seed: int) -> np.ndarray:
    """The vertices where ``eligible`` (n,) bool holds, in an order drawn from ``seed``:
    (k,) int64; empty when none is eligible."""
    chosen = np.flatnonzero(np.asarray(eligible, dtype=bool)).astype(np.int64)
    return chosen[np.random.default_rng(seed).permutation(len(chosen))]


def mesh_edges(faces: np.ndarray) -> np.ndarray:
    """The undirected edges of triangles ``faces`` (m, 3): (e, 2) int64, each once, sorted."""
    faces = np.asarray(faces, dtype=np.int64)
    pairs = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(pairs, axis=1), axis=0)


def hop_distances(count: int, edges: np.ndarray, sources) -> np.ndarray:
    """Fewest edges from any of ``sources`` to each of ``count`` vertices: (count,) float
    (inf where no path leads)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import shortest_path

    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(count, count)).tocsr()
    sources = np.atleast_1d(np.asarray(sources, dtype=np.int64))
    return shortest_path(graph, directed=False, unweighted=True, indices=sources).min(axis=0)


def distinct_candidates(order: np.ndarray, k: int, count: int, edges: np.ndarray, hops: int) -> np.ndarray:
    """Up to ``k`` centres from ``order`` ((r,) int, best first) at distinct places (module
    docstring): (<= k,) int64, fewer only when ``order`` runs out.

    count, edges : the mesh's vertex count and undirected edges (e, 2)
    hops : the balls' hop radius h (>= 0)
    """
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ValueError(f"k must be an int >= 1, got {k!r}")
    order = np.asarray(order, dtype=np.int64)
    if len(order) == 0:
        return order.copy()
    chosen = [int(order[0])]
    nearest = hop_distances(count, edges, chosen)
    while len(chosen) < k:
        reachable = nearest[np.isfinite(nearest)]
        farthest = reachable.max() if len(reachable) else 0.0
        gap = min(2 * hops + 1, int(np.ceil(farthest / 2)))
        if gap < 1:
            break
        far_enough = order[nearest[order] >= gap]
        if len(far_enough) == 0:
            break
        chosen.append(int(far_enough[0]))
        nearest = np.minimum(nearest, hop_distances(count, edges, chosen[-1:]))
    return np.array(chosen, dtype=np.int64)


def local_order(vertices: np.ndarray, faces: np.ndarray, cage: str, **options) -> np.ndarray:
    """The ``local`` ranking: vertices by the paper's S (cage ``S2``) or W (``S1``) of their
    one-ring ball, best first (the paper's ranking rules at hop radius 1). ``options``:
    score_mesh's ``geodesic``-independent options (``winding``, ``min_ring_edges``,
    ``slip_cone``); the ball is always the one ring."""
    from geocage.scores.scoring import score_mesh

    if cage not in ("S2", "S1"):
        raise ValueError(f"cage must be 'S2' or 'S1', got {cage!r}")
    vertices = np.asarray(vertices, dtype=np.float64)
    edges = mesh_edges(faces)
    edge = float(np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1).mean())
    # 1.5 mean edge lengths: one hop, whatever rounding separates this mean from score_mesh's own
    result = score_mesh(vertices, faces, 1.5 * edge, geodesic="hops", hop_distance="edges", ranking="paper",
                        **{k: v for k, v in options.items() if k in ("winding", "min_ring_edges", "slip_cone")})
    if result.max_hops != 1:
        raise AssertionError(f"the one-ring ball has hop radius {result.max_hops}, not 1")
    return result.best_sphere() if cage == "S2" else result.best_circle()
