"""Baseline rankings and k distinct candidates (geocage/scores/candidates.py) on small meshes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from geocage.scores import candidates as cand
from geocage.scores.scoring import score_mesh


def bumpy_sphere(seed: int = 4, subdivisions: int = 3):
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
    rng = np.random.default_rng(seed)
    vertices = mesh.vertices * (1 + 0.05 * rng.uniform(-1, 1, size=(len(mesh.vertices), 1)))
    return vertices, np.asarray(mesh.faces)


def test_a_random_order_is_a_permutation_fixed_by_its_seed():
    a, b, c = cand.random_order(500, 7), cand.random_order(500, 7), cand.random_order(500, 8)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.array_equal(np.sort(a), np.arange(500))
    with pytest.raises(ValueError, match="no centre"):
        cand.random_order(0, 1)


def test_a_random_eligible_order_draws_only_eligible_centres():
    eligible = np.arange(300) % 3 == 0
    order = cand.random_eligible_order(eligible, 11)
    assert set(order.tolist()) == set(np.flatnonzero(eligible).tolist())
    assert not np.array_equal(order, np.sort(order))  # shuffled
    assert len(cand.random_eligible_order(np.zeros(5, dtype=bool), 1)) == 0


def test_candidates_are_disjoint_balls_where_the_mesh_has_room():
    vertices, faces = bumpy_sphere()
    result = score_mesh(vertices, faces, np.pi / 4)
    edges = cand.mesh_edges(faces)
    chosen = cand.distinct_candidates(result.best_sphere(), 3, len(vertices), edges, result.max_hops)
    assert len(chosen) == 3 and chosen[0] == result.best_sphere(1)[0]
    balls = [set(result.ball(int(p)).tolist()) for p in chosen]
    assert all(not balls[i] & balls[j] for i in range(3) for j in range(i + 1, 3))
    # each is the best-ranked centre far enough from the earlier ones
    order = result.best_sphere()
    for i in range(1, 3):
        apart = cand.hop_distances(len(vertices), edges, chosen[:i]) >= 2 * result.max_hops + 1
        assert chosen[i] == order[apart[order]][0]


def test_candidates_are_distinct_places_when_every_ball_is_the_whole_object():
    vertices, faces = bumpy_sphere()
    result = score_mesh(vertices, faces, np.pi)  # scale 1: every ball covers most of the sphere
    assert result.ball_sizes.min() > len(vertices) / 2  # no two balls are disjoint
    edges = cand.mesh_edges(faces)
    chosen = cand.distinct_candidates(result.best_sphere(), 3, len(vertices), edges, result.max_hops)
    assert len(set(chosen.tolist())) == 3
    first = cand.hop_distances(len(vertices), edges, chosen[:1])
    assert first[chosen[1]] >= np.ceil(first.max() / 2)  # half the largest separation at least
    neighbours = cand.hop_distances(len(vertices), edges, chosen[:2])
    assert neighbours[chosen[2]] >= 2  # never a neighbouring vertex of an earlier candidate


def test_candidates_refuse_a_bad_k_and_stop_when_the_order_runs_out():
    vertices, faces = bumpy_sphere(subdivisions=1)
    edges = cand.mesh_edges(faces)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="k must be"):
            cand.distinct_candidates(np.arange(len(vertices)), bad, len(vertices), edges, 1)
    assert cand.distinct_candidates(np.array([3]), 3, len(vertices), edges, 1).tolist() == [3]
    assert cand.distinct_candidates(np.arange(len(vertices)), 1, len(vertices), edges, 1).tolist() == [0]


def test_the_local_ranking_scores_the_one_ring():
    vertices, faces = bumpy_sphere()
    result = score_mesh(vertices, faces, np.pi / 4, ranking="paper")
    edges = cand.mesh_edges(faces)
    ring_sum = result.gauss_curvature.copy()  # S of the one-ring ball: K of p and its neighbours
    np.add.at(ring_sum, edges[:, 0], result.gauss_curvature[edges[:, 1]])
    np.add.at(ring_sum, edges[:, 1], result.gauss_curvature[edges[:, 0]])
    order = cand.local_order(vertices, faces, "S2")
    eligible = np.flatnonzero(~result.concave)
    assert np.isclose(ring_sum[order[0]], ring_sum[eligible].max())
    assert not np.isclose(ring_sum[order[0]], result.sphere_score[order[0]])  # not the r-ball's S
    assert set(cand.local_order(vertices, faces, "S1").tolist()) == set(range(len(vertices)))
    with pytest.raises(ValueError, match="cage"):
        cand.local_order(vertices, faces, "S3")
