"""geocage.scores.ranking through geocage.scores.scoring.score_mesh: the holdable ranking against the paper's.

Synthetic meshes with known answers: a thin appendage and a tiny handle (rings that must
not count as closed), a torus (handle rings that must), a dumbbell against a cone (slip
margins), a cup (its inner floor is not a place to grasp), and vertex permutations.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from geocage.scores import ranking, slip
from geocage.scores.geodesic import mesh_graph
from geocage.scores.scoring import TWO_PI, score_mesh

ROOT = Path(__file__).resolve().parent.parent


def _arrays(mesh) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def _remeshed(mesh: trimesh.Trimesh, target: int) -> tuple[np.ndarray, np.ndarray]:
    """Isotropic remesh (gpytoolbox, as the pipeline does) to about ``target`` vertices."""
    import gpytoolbox

    length = np.sqrt(2 * mesh.area / (np.sqrt(3) * target))
    v, f = gpytoolbox.remesh_botsch(np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.int32), 10,
                                    length, True)
    return np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)


@functools.lru_cache(maxsize=None)
def spiked_sphere():
    """A unit sphere with a thin, tilted triangular spike: rings about one mean edge round."""
    spike = trimesh.creation.cylinder(radius=0.03, height=0.8, sections=3)
    spike.apply_translation([0, 0, 1.2])
    spike.apply_transform(trimesh.transformations.rotation_matrix(0.6, [1, 0, 0]))
    return _arrays(trimesh.boolean.union([trimesh.creation.icosphere(3), spike], engine="manifold"))


@functools.lru_cache(maxsize=None)
def arched_sphere():
    """A unit sphere with a tiny arch on top (genus 1): the handle noise grows on thin parts."""
    arch = trimesh.creation.torus(0.12, 0.025, major_sections=24, minor_sections=4)
    arch.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    arch.apply_translation([0, 0, 1.0])
    mesh = trimesh.boolean.union([trimesh.creation.icosphere(3), arch], engine="manifold")
    assert mesh.euler_number == 0
    return _arrays(mesh)


@functools.lru_cache(maxsize=None)
def dumbbell():
    """Balls of radius 0.35 at x = +-0.7 on a bar of radius 0.12 (the project's dumbbells), remeshed."""
    return _remeshed(trimesh.load(ROOT / "data" / "raw" / "dumbbells.ply"), 1500)


@functools.lru_cache(maxsize=None)
def cone():
    """A cone of base radius 0.5 and height 1.5 (tip up), remeshed."""
    return _remeshed(trimesh.creation.cone(radius=0.5, height=1.5, sections=48), 1200)


@functools.lru_cache(maxsize=None)
def cup():
    """The project's cup, bounding radius 1 (its frame: floor inside at z = 0.08 before scaling), remeshed."""
    mesh = trimesh.load(ROOT / "data" / "raw" / "cup.ply")
    centre, radius = trimesh.nsphere.minimum_nsphere(mesh.vertices)
    mesh.apply_translation(-centre)
    mesh.apply_scale(1.0 / radius)
    v, f = _remeshed(mesh, 1000)
    return v, f, centre, radius


@functools.lru_cache(maxsize=None)
def noisy_ellipsoid():
    v, f = _arrays(trimesh.creation.icosphere(3))
    rng = np.random.default_rng(11)
    return v * [1.0, 0.7, 0.5] + rng.uniform(-0.01, 0.01, v.shape), f


def _short_loops_not_round_z(result):
    paths = result._paths
    return np.nonzero(paths.closed & (paths.perimeter < 4 * result.mean_edge_length)
                      & (paths.swept < TWO_PI - ranking.WIND_TOL))[0]


# ----------------------------------------------------------------------------- closed rings

@pytest.mark.parametrize("mesh, radius, separating", [(spiked_sphere, 0.8, True), (arched_sphere, 0.8, False)],
                         ids=["thin-appendage", "tiny-handle"])
def test_short_loops_that_do_not_go_round_z_do_not_count_as_closed(mesh, radius, separating):
    vertices, faces = mesh()
    paper = score_mesh(vertices, faces, radius, ranking="paper")
    holdable = score_mesh(vertices, faces, radius)
    loops = _short_loops_not_round_z(holdable)
    assert len(loops) >= 4
    assert (holdable._paths.perimeter[loops] < 1.5 * holdable.mean_edge_length).all()  # about one edge round
    assert (paper.winding[loops] == TWO_PI).all()  # the paper counts every closed piece as a full winding
    assert np.array_equal(holdable.winding[loops], holdable.winding_swept[loops])
    assert (holdable.winding[loops] < 1e-6).all()
    assert (holdable.closed_non_separating[loops] == (not separating)).all()
    # every ring that does go round Z, or is long, keeps its 2 pi
    others = holdable._paths.closed & ~np.isin(np.arange(len(vertices)), loops)
    assert (holdable.winding[others] == TWO_PI).all()


def test_a_torus_handle_ring_counts_as_closed():
    vertices, faces = _arrays(trimesh.creation.torus(0.7, 0.3, major_sections=24, minor_sections=12))
    result = score_mesh(vertices, faces, 1.6)
    rings = np.nonzero(result._paths.closed)[0]
    assert len(rings) > 100
    # rings round the tube: they do not go round Z (the ball's centre lies off the tube) ...
    assert (result.winding_swept[rings] < 1e-6).all()
    # ... but they are handles, non-separating and 2 pi 0.3 round: full windings
    assert result.closed_non_separating[rings].all()
    assert (result._paths.perimeter[rings] > 4 * result.mean_edge_length).all()
    assert (result.winding[rings] == TWO_PI).all()
    assert result.best_circle(1)[0] in rings and np.isinf(result.slip_margin(int(result.best_circle(1)[0])))


@pytest.mark.parametrize("mesh, genus", [
    (lambda: _arrays(trimesh.creation.icosphere(2)), 0),
    (lambda: _arrays(trimesh.creation.torus(0.7, 0.3, major_sections=24, minor_sections=12)), 1),
    (arched_sphere, 1),
    (lambda: _arrays(trimesh.creation.cylinder(0.3, 1.0, sections=24)), 0),
], ids=["sphere", "torus", "arched-sphere", "cylinder"])
def test_cut_parity_agrees_with_connected_components(mesh, genus):
    """The homology test of separation against cutting the vertex graph along each ring."""
    vertices, faces = mesh()
    graph = mesh_graph(vertices, faces)
    parity = ranking.CutParity(len(vertices), faces, graph.edges)
    assert parity.valid and parity.generators == 2 * genus
    for radius in (0.5, 1.0, 1.6):
        result = score_mesh(vertices, faces, radius)
        paths = result._paths
        use = np.repeat(paths.closed, np.diff(paths.ptr))
        use[paths.ptr[1:][paths.closed] - 1] = False
        fast = parity.non_separating(paths.ptr, paths.edge_u, paths.edge_w, use)
        n = len(vertices)
        for p in np.nonzero(paths.closed)[0][::7]:
            part = paths.crossings(p)
            cut = np.minimum(paths.edge_u[part], paths.edge_w[part]) * n + np.maximum(paths.edge_u[part],
                                                                                      paths.edge_w[part])
            kept = graph.edges[~np.isin(graph.edges[:, 0] * n + graph.edges[:, 1], cut)]
            _, label = connected_components(csr_matrix((np.ones(len(kept)), (kept[:, 0], kept[:, 1])),
                                                       shape=(n, n)), directed=False)
            assert fast[p] == (label[paths.edge_u[part][0]] == label[paths.edge_w[part][0]]), (radius, p)
            if not fast[p]:  # the tree-parity sides are the two components
                side = parity.sides(np.zeros(part.stop - part.start, dtype=np.int64), paths.edge_u[part],
                                    paths.edge_w[part], 1)[0]
                same = label == label[paths.edge_u[part][0]]
                touched = same | (label == label[paths.edge_w[part][0]])
                assert (side[touched] == side[paths.edge_u[part][0]]).tolist() == same[touched].tolist()


# ----------------------------------------------------------------------------- slip margin

def test_a_dumbbell_bar_ring_has_a_larger_slip_margin_than_a_ring_at_a_cone_tip():
    vertices, faces = dumbbell()
    result = score_mesh(vertices, faces, 0.5)  # a ball on the bar wraps it (circumference 0.75)
    bar = np.nonzero((np.abs(vertices[:, 0]) < 0.1) & result._paths.closed
                     & (result.winding_swept > TWO_PI - 1e-6))[0]
    assert len(bar) > 10
    margins = np.array([result.slip_margin(int(p)) for p in bar])
    # the end balls (radius 0.35) must pass the ring round the bar (radius 0.12)
    assert margins.min() > 0.15 and margins.max() < 0.4

    vertices, faces = cone()
    result = score_mesh(vertices, faces, 0.5)
    tip = np.nonzero((vertices[:, 2] > 0.7) & result._paths.closed & (result.winding_swept > TWO_PI - 1e-6))[0]
    assert len(tip) >= 5
    margins = np.array([result.slip_margin(int(p)) for p in tip])
    # the tip slides out of any ring near it (up to the sagitta of the ring's chords)
    assert margins.max() < 0.03


@functools.lru_cache(maxsize=None)
def capsule():
    """A capsule of radius 0.15 and length 1.5 along z, remeshed."""
    return _remeshed(trimesh.creation.capsule(height=1.2, radius=0.15, count=[24, 24]), 1500)


def test_an_oblique_ring_round_a_cylinder_slides_off_within_the_cone():
    """The pony's leg-root rings: a ring whose plane is tilted 20 degrees from a cylinder's axis
    cannot slide off along its own axis A (the cylinder's oblique shadow leaves its polygon), but
    it slides off along the cylinder, which is 20 degrees from A: within the default cone."""
    from geocage.scores.scoring import face_components
    from geocage.scores.winding import face_twins, plane_frames, winding_paths

    vertices, faces = capsule()
    n = len(vertices)
    balls = score_mesh(vertices, faces, 1.0)._balls  # balls that cover the middle's rings
    tilt = np.radians(20.0)
    axes = np.tile([np.sin(tilt), 0.0, np.cos(tilt)], (n, 1))
    centres = np.column_stack([np.zeros(n), np.zeros(n), vertices[:, 2]])  # on the cylinder's axis
    graph = mesh_graph(vertices, faces)
    twins, slots = face_twins(faces, n)
    paths = winding_paths(vertices, faces, twins, slots, balls, graph.neighbours, centres, axes)
    middle = np.nonzero((np.abs(vertices[:, 2]) < 0.2) & paths.closed)[0]
    assert len(middle) > 50 and (paths.swept[middle] >= TWO_PI - ranking.WIND_TOL).all()
    component = face_components(faces, n)[1]

    def margins(cone):
        return ranking.SlipMargins(vertices, graph.edges, component, centres, axes, paths, np.zeros(n, dtype=bool),
                                   plane_frames(axes), None, slip_cone=cone)(middle)

    along_a, in_cone, short_cone = margins(0.0), margins(60.0), margins(10.0)
    assert along_a.min() > 0.1  # half the oblique shadow's excess, tan(20 deg) x the caps' length
    assert in_cone.max() < 0.01  # the polygon's chords only
    assert (short_cone > in_cone).all() and short_cone.min() > 0.05  # 10 degrees is not enough tilt


def test_slide_directions():
    slants = ranking.slide_slants(60.0)
    assert slants.shape == (1 + 6 * slip.SLIP_AZIMUTHS, 2) and not slants[0].any()
    tilts = np.degrees(np.arctan(np.linalg.norm(slants[1:], axis=1)))
    assert np.allclose(np.unique(np.round(tilts, 6)), [10, 20, 30, 40, 50, 60])
    assert ranking.slide_slants(0.0).shape == (1, 2)
    with pytest.raises(ValueError, match="slip_cone must be in"):
        ranking.slide_slants(90.0)


@pytest.mark.parametrize("radius", [0.3, 0.5])
def test_lazy_circle_ranking_equals_the_exhaustive_sort(radius):
    vertices, faces = dumbbell()
    result = score_mesh(vertices, faces, radius)
    n = len(vertices)
    margins = np.array([result.slip_margin(p) for p in range(n)])
    height = np.abs(np.einsum("ij,ij->i", vertices - result.centres, result.axes))
    key = lambda values: np.where(np.isfinite(values), np.rint(np.nan_to_num(values, posinf=0) / 1e-9),  # noqa
                                  np.inf)
    expected = np.lexsort((np.arange(n), key(height), -key(margins), -np.rint(result.winding / 1e-9)))
    for top in (1, 5, 40):
        fresh = score_mesh(vertices, faces, radius)
        assert np.array_equal(fresh.best_circle(top), expected[:top]), top
        rings = list(fresh._margins._rings.values())
        if radius == 0.5:  # bar rings tie at 2 pi: many are shown to lose without their exact margin
            assert sum("below" in ring for ring in rings) > 20
            assert sum(ring["margin"] is not None for ring in rings) >= top


# ----------------------------------------------------------------------------- S2

def test_the_cup_inner_floor_is_excluded_for_sphere_caging():
    vertices, faces, centre, radius = cup()
    floor_z = (0.08 - centre[2]) / radius
    result = score_mesh(vertices, faces, np.pi / 4)
    up = result.normals[:, 2] > 0.95
    horizontal = np.hypot(vertices[:, 0] - (-centre[0] / radius), vertices[:, 1] - (-centre[1] / radius))
    inner_floor = up & (np.abs(vertices[:, 2] - floor_z) < 0.02) & (horizontal < 0.25 / radius)
    outer_bottom = (result.normals[:, 2] < -0.95) & (np.abs(vertices[:, 2] + centre[2] / radius) < 0.02)
    assert inner_floor.sum() > 10 and outer_bottom.sum() > 10
    assert result.bends_toward_hand[inner_floor].all()
    assert not result.bends_toward_hand[outer_bottom].any()
    best = result.best_sphere(5)
    assert not inner_floor[best].any()
    paper = score_mesh(vertices, faces, np.pi / 4, ranking="paper")
    assert not paper.bends_toward_hand[paper.best_sphere(1)].any() or inner_floor[paper.best_sphere(1)].any()


def test_sphere_ties_are_broken_by_the_half_radius_score():
    vertices, faces = noisy_ellipsoid()
    result = score_mesh(vertices, faces, 4.0)  # every ball is the whole ellipsoid: S = 4 pi for all
    assert np.abs(result.sphere_score - 4 * np.pi).max() < 1e-9
    best = result.best_sphere(3)
    half = np.array([result.half_radius_sphere_score(int(p)) for p in range(len(vertices))])
    eligible = result.sphere_eligible()
    assert best[0] == np.nonzero(eligible)[0][np.argmax(half[eligible])]
    assert half[best[0]] >= half[best[1]] >= half[best[2]]
    assert score_mesh(vertices, faces, 4.0, ranking="paper").best_sphere(1)[0] == np.nonzero(~result.concave)[0][0]


# ----------------------------------------------------------------------------- invariance

@pytest.mark.parametrize("radius", [0.6, 1.2, 4.0])
def test_holdable_choices_do_not_depend_on_vertex_order(radius):
    vertices, faces = noisy_ellipsoid()
    rng = np.random.default_rng(5)
    perm = rng.permutation(len(vertices))  # new vertex i is old vertex perm[i]
    inverse = np.argsort(perm)
    permuted = score_mesh(vertices[perm], inverse[faces], radius)
    original = score_mesh(vertices, faces, radius)
    assert perm[permuted.best_sphere(1)[0]] == original.best_sphere(1)[0]
    assert perm[permuted.best_circle(1)[0]] == original.best_circle(1)[0]
    # and the paper's ranking does depend on it where scores tie
    if radius == 4.0:
        paper, paper_permuted = (score_mesh(v, f, radius, ranking="paper")
                                 for v, f in ((vertices, faces), (vertices[perm], inverse[faces])))
        assert perm[paper_permuted.best_sphere(1)[0]] != paper.best_sphere(1)[0]


def test_cut_parity_counts_generators_without_isolated_vertices():
    vertices, faces = _arrays(trimesh.creation.torus(0.7, 0.3, major_sections=24, minor_sections=12))
    vertices = np.vstack([vertices, [[5.0, 5.0, 5.0]]])  # a vertex in no face
    graph = mesh_graph(vertices, faces)
    labels = connected_components(csr_matrix((np.ones(len(graph.edges)), (graph.edges[:, 0], graph.edges[:, 1])),
                                             shape=(len(vertices),) * 2), directed=False)[1]
    for known in (None, labels):
        parity = ranking.CutParity(len(vertices), faces, graph.edges, known)
        assert parity.valid and parity.generators == 2
        assert parity._homology[1].shape[0] == 2  # the tree-cotree leaves exactly 2g edges


def test_cut_parity_from_known_labels_and_counts_builds_the_same_tree():
    """score_mesh hands CutParity the face components and edge counts it already has: the
    spanning forest, levels and generators must be those found from scratch, on a mesh
    with a boundary (capped by cones), two components and a vertex in no face."""
    cup = trimesh.creation.cylinder(0.3, 1.0, sections=24)
    keep = cup.face_normals[:, 2] < 0.5  # open at the top: one boundary loop
    torus = trimesh.creation.torus(0.7, 0.3, major_sections=16, minor_sections=8)
    torus.apply_translation([3.0, 0.0, 0.0])
    v1, f1 = _arrays(cup)
    v2, f2 = _arrays(torus)
    vertices = np.vstack([v1, v2, [[9.0, 9.0, 9.0]]])
    faces = np.vstack([f1[keep], f2 + len(v1)])
    graph = mesh_graph(vertices, faces)
    n = len(vertices)
    pairs = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    counts = np.unique(pairs[:, 0] * n + pairs[:, 1], return_counts=True)[1]
    rows = np.r_[faces[:, 0], faces[:, 0]]
    labels = connected_components(csr_matrix((np.ones(len(rows)), (rows, np.r_[faces[:, 1], faces[:, 2]])),
                                             shape=(n, n)), directed=False)[1]
    scratch = ranking.CutParity(n, faces, graph.edges)
    known = ranking.CutParity(n, faces, graph.edges, labels, counts)
    assert scratch.valid and known.valid and scratch.generators == known.generators == 2
    assert scratch._components[0] == known._components[0] == 2
    for a, b in zip(scratch._tree[:2], known._tree[:2]):
        assert np.array_equal(a, b)
    assert [level.tolist() for level in scratch._tree[2]] == [level.tolist() for level in known._tree[2]]
    with pytest.raises(ValueError, match="counts must have one entry per edge"):
        ranking.CutParity(n, faces, graph.edges, labels, counts[:-1])


def test_ring_records_made_in_blocks_equal_one_block(monkeypatch):
    """SlipMargins makes its ring records in blocks (bounded memory on large meshes): the
    margins, bounds and rankings do not depend on the block size."""
    vertices, faces = dumbbell()
    whole = score_mesh(vertices, faces, 0.5)
    monkeypatch.setattr(ranking, "BLOCK_VALUES", 3 * len(vertices))  # three rings per block
    blocked = score_mesh(vertices, faces, 0.5)
    closed = np.nonzero(whole._paths.closed)[0]
    assert len(closed) > 10
    assert np.array_equal(whole._margins.upper_bounds(closed), blocked._margins.upper_bounds(closed))
    assert np.array_equal(whole._margins(closed), blocked._margins(closed))
    assert np.array_equal(whole.best_circle(5), blocked.best_circle(5))


def test_breadth_first_forest_equals_scipy():
    """CutParity's compiled spanning forest is scipy's breadth_first_order, tree by tree:
    the same parents and the same visiting order (isolated vertices stay roots)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import breadth_first_order

    rng = np.random.default_rng(3)
    n = 60
    edges = np.unique(np.sort(rng.integers(0, 50, (90, 2)), axis=1), axis=0)
    edges = edges[edges[:, 0] != edges[:, 1]].astype(np.int64)  # vertices 50..59 isolated
    both = (np.r_[edges[:, 0], edges[:, 1]], np.r_[edges[:, 1], edges[:, 0]])
    adjacency = csr_matrix((np.ones(2 * len(edges)), both), shape=(n, n))
    _, label = ranking.connected_components(adjacency, directed=False)
    _, roots = np.unique(label, return_index=True)
    parent, order = ranking._bfs_forest(n, edges, roots.astype(np.int64))
    expected_parent, visits = np.full(n, -1), []
    for root in roots[np.diff(adjacency.indptr)[roots] > 0]:
        visit, pred = breadth_first_order(adjacency, int(root), directed=False, return_predecessors=True)
        expected_parent[visit[1:]] = pred[visit[1:]]
        visits.extend(visit[1:].tolist())
    assert np.array_equal(parent, expected_parent) and order.tolist() == visits
    assert len(roots) > 10  # several trees and isolated vertices were exercised


def test_kruskal_forest_equals_scipy_minimum_spanning_tree():
    """The compiled dual forest keeps exactly the edges scipy's minimum_spanning_tree keeps
    when edge i weighs i + 1 (distinct weights: one minimum forest), on a graph with several
    components and cycles."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import minimum_spanning_tree

    rng = np.random.default_rng(5)
    n = 80
    pairs = np.unique(np.sort(rng.integers(0, 70, (150, 2)), axis=1), axis=0)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    pairs = pairs[rng.permutation(len(pairs))]  # weight order is not index order of the nodes
    kept = ranking._kruskal(pairs[:, 1].copy(), pairs[:, 0].copy(), n)
    weights = np.arange(1, len(pairs) + 1, dtype=np.float64)
    forest = minimum_spanning_tree(coo_matrix((weights, (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()).tocoo()
    assert kept.tolist() == sorted((np.rint(forest.data).astype(np.int64) - 1).tolist())
    assert 0 < len(kept) < len(pairs) - 10  # cycles were rejected


@pytest.mark.parametrize("mesh", [lambda: _arrays(trimesh.creation.torus(0.7, 0.3, major_sections=24,
                                                                         minor_sections=12)),
                                  arched_sphere, lambda: _two_tori()], ids=["torus", "arched-sphere", "two-tori"])
def test_compiled_homology_and_parities_equal_the_numpy_reference(mesh):
    """CutParity's compiled homology (dual forest and generator paths) and ring parities give
    the arrays of the scipy and numpy reference, on every closed ring of three radii."""
    vertices, faces = mesh()
    graph = mesh_graph(vertices, faces)
    parity = ranking.CutParity(len(vertices), faces, graph.edges)
    assert parity.valid and parity.generators >= 2
    compiled, reference = parity.homology(compiled=True), parity.homology(compiled=False)
    for a, b in zip(compiled, reference):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    found = 0
    for radius in (0.5, 1.0, 1.6):
        paths = score_mesh(vertices, faces, radius)._paths
        use = np.repeat(paths.closed, np.diff(paths.ptr))
        fast = parity.non_separating(paths.ptr, paths.edge_u, paths.edge_w, use)
        slow = parity.non_separating(paths.ptr, paths.edge_u, paths.edge_w, use, compiled=False)
        assert fast.dtype == slow.dtype and np.array_equal(fast, slow), radius
        found += int(fast.sum())
    assert found > 0  # handles were found, not only separating rings


def _two_tori():
    a = trimesh.creation.torus(0.7, 0.3, major_sections=20, minor_sections=10)
    b = trimesh.creation.torus(0.5, 0.2, major_sections=16, minor_sections=8)
    b.apply_translation([3.0, 0.0, 0.0])
    return _arrays(trimesh.util.concatenate([a, b]))


def test_ring_sides_down_the_tree_equal_the_cut_graph_components():
    """SlipMargins' compiled sides (crossing parity down CutParity's tree, with each side's
    reach and size) against cutting the edge graph along each ring, on two components (a
    dumbbell and a cone beside it): the same sides, bounds and margins, exactly."""
    bar, bar_faces = dumbbell()
    tip, tip_faces = cone()
    vertices = np.vstack([bar, tip + [0.0, 3.0, 0.0]])
    faces = np.vstack([bar_faces, tip_faces + len(bar)])
    result = score_mesh(vertices, faces, 0.5)
    fast = result._margins
    assert fast.topology is not None and len(np.unique(fast.component)) == 2
    slow = ranking.SlipMargins(fast.vertices, fast.edges, fast.component, fast.centres, fast.axes, fast.paths,
                               fast.non_separating, (fast.e1, fast.e2), None, slip_cone=60.0)
    closed = np.nonzero(fast.paths.closed & ~fast.non_separating)[0]
    assert len(closed) > 20 and len(np.unique(fast.component[closed])) == 2
    assert np.array_equal(fast.upper_bounds(closed), slow.upper_bounds(closed))
    assert np.array_equal(fast(closed), slow(closed))
    for a, b in zip(fast._records(closed), slow._records(closed)):  # the same two sides, in either order
        pairs = [(a["sides"], a["counts"]), (a["sides"][::-1], a["counts"][::-1])]
        assert any(all(np.array_equal(x, y) for x, y in zip(sides, b["sides"])) and counts == b["counts"]
                   for sides, counts in pairs)
