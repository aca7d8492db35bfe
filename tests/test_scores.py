"""stages.scores: curvature, geodesic balls, S^2 sphere score, S^1 winding angle, rankings.

Small synthetic meshes, strongest predicates that hold, and an independent per-vertex
Python reference for the balls, moments and winding paths.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import networkx as nx
import numpy as np
import pytest
import trimesh

import geocage.scores.winding as winding
from geocage.scores.scoring import SCORE_TIE_TOL, TWO_PI, score_mesh

GB_TOL = 1e-9  # Gauss-Bonnet and curvature cross-checks


# ----------------------------------------------------------------------------- meshes

def _arrays(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


@functools.lru_cache(maxsize=None)
def sphere(subdivisions: int = 3):
    return _arrays(trimesh.creation.icosphere(subdivisions))


@functools.lru_cache(maxsize=None)
def ellipsoid(subdivisions: int = 2, noise: float = 0.01, seed: int = 3):
    """A noisy ellipsoid: no symmetric ties in the ball axes or plane sides."""
    v, f = sphere(subdivisions)
    rng = np.random.default_rng(seed)
    v = v * [1.0, 0.7, 0.5] + rng.uniform(-noise, noise, v.shape)
    return v, f


@functools.lru_cache(maxsize=None)
def torus(major_sections: int = 32, minor_sections: int = 16):
    return _arrays(trimesh.creation.torus(0.7, 0.3, major_sections=major_sections, minor_sections=minor_sections))


@functools.lru_cache(maxsize=None)
def double_torus():
    first = trimesh.creation.torus(0.5, 0.2)
    second = first.copy()
    second.apply_translation([0.9, 0.0, 0.0])
    mesh = trimesh.boolean.union([first, second], engine="manifold")
    assert mesh.is_watertight and mesh.euler_number == -2
    return _arrays(mesh)


@functools.lru_cache(maxsize=None)
def triangle_grid(nx_: int = 31, ny: int = 31, spacing: float = 1 / 15):
    """Flat equilateral lattice in z = 0 (an open plate), interior angles sum to 2 pi."""
    i, j = np.meshgrid(np.arange(nx_), np.arange(ny))
    x = (i + 0.5 * (j % 2)) * spacing
    y = j * spacing * np.sqrt(3) / 2
    vertices = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    index = np.arange(nx_ * ny).reshape(ny, nx_)
    faces = []
    for row in range(ny - 1):
        for col in range(nx_ - 1):
            a, b, c, d = index[row, col], index[row, col + 1], index[row + 1, col], index[row + 1, col + 1]
            faces += [[a, b, c], [b, d, c]] if row % 2 == 0 else [[a, b, d], [a, d, c]]
    return vertices, np.asarray(faces, dtype=np.int64)


@functools.lru_cache(maxsize=None)
def capsule():
    """Long thin capsule (length 2, radius 0.1), isotropically remeshed."""
    import gpytoolbox

    mesh = trimesh.creation.capsule(height=1.8, radius=0.1)
    v, f = gpytoolbox.remesh_botsch(mesh.vertices, mesh.faces.astype(np.int32), 10, 0.03, True)
    return np.asarray(v - v.mean(axis=0), dtype=np.float64), np.asarray(f, dtype=np.int64)


@functools.lru_cache(maxsize=None)
def bumpy_sphere():
    """Icosphere with radial bumps: whole-mesh balls stall the seed descent on them."""
    v, f = sphere(3)
    return v * (1 + 0.2 * np.sin(5 * v[:, 0]) * np.sin(5 * v[:, 1]) * np.sin(5 * v[:, 2]))[:, None], f


def dented_sphere():
    """Icosphere with a bowl pushed into it around +z: concave centres there."""
    v, f = sphere(3)
    v = v.copy()
    cap = v[:, 2] > 0.8
    v[cap, 2] = 0.8 - (v[cap, 2] - 0.8) * 2.0
    return v, f


def mesh_graph(vertices, faces) -> nx.Graph:
    graph = nx.Graph()
    graph.add_nodes_from(range(len(vertices)))
    for a, b, c in faces:
        for u, w in ((a, b), (b, c), (c, a)):
            graph.add_edge(int(u), int(w), length=float(np.linalg.norm(vertices[u] - vertices[w])))
    return graph


# ----------------------------------------------------------------------------- curvature

@pytest.mark.parametrize("mesh, chi", [(lambda: sphere(3), 2), (lambda: torus(), 0), (double_torus, -2),
                                       (lambda: ellipsoid(3), 2), (triangle_grid, 1)],
                         ids=["sphere", "torus", "double-torus", "noisy-ellipsoid", "open-plate"])
def test_gauss_bonnet(mesh, chi):
    vertices, faces = mesh()
    result = score_mesh(vertices, faces, 0.3)
    assert abs(result.gauss_curvature.sum() - TWO_PI * chi) < GB_TOL


@pytest.mark.parametrize("mesh", [lambda: sphere(3), lambda: torus(), double_torus, lambda: ellipsoid(3)],
                         ids=["sphere", "torus", "double-torus", "noisy-ellipsoid"])
def test_curvature_matches_libigl_and_trimesh(mesh):
    import igl

    vertices, faces = mesh()
    curvature = score_mesh(vertices, faces, 0.3).gauss_curvature
    assert np.abs(curvature - igl.gaussian_curvature(vertices, faces)).max() < GB_TOL
    defects = trimesh.curvature.vertex_defects(trimesh.Trimesh(vertices, faces, process=False))
    assert np.abs(curvature - defects).max() < GB_TOL


def test_boundary_vertices_use_the_geodesic_curvature_convention():
    vertices, faces = triangle_grid()
    result = score_mesh(vertices, faces, 0.3)
    # a straight boundary vertex of the lattice has face angles summing to pi: K = 0,
    # a corner with angle pi/3 has K = 2 pi/3
    assert np.abs(result.gauss_curvature[result.boundary & (np.abs(result.gauss_curvature) > 1e-9)]).min() > 0.5
    assert np.abs(result.gauss_curvature).max() < np.pi
    interior = ~result.boundary
    assert np.abs(result.gauss_curvature[interior]).max() < 1e-12


# ----------------------------------------------------------------------------- sphere score

def test_full_sphere_ball_scores_four_pi():
    vertices, faces = sphere(3)
    n = len(vertices)
    # heat distances are true geodesics: r = pi reaches the antipode. Edge paths and hop
    # counts overestimate geodesics (up to 2/sqrt(3) on a triangular lattice), so they need
    # a larger radius to cover the sphere: r = pi leaves 31 (hops) and 7 (edges) vertices out.
    for geodesic, radius in [("heat", np.pi), ("edges", 1.2 * np.pi), ("hops", 1.2 * np.pi), ("hops", 4 * np.pi)]:
        result = score_mesh(vertices, faces, radius, geodesic=geodesic)
        assert (result.ball_sizes == n).all(), geodesic
        assert np.abs(result.sphere_score - 4 * np.pi).max() < GB_TOL, geodesic


def test_small_ball_on_flat_grid_scores_zero():
    vertices, faces = triangle_grid()
    result = score_mesh(vertices, faces, 0.3)
    ball_reaches_boundary = np.array([result.boundary[result.ball(p)].any() for p in range(len(vertices))])
    inner = np.nonzero(~ball_reaches_boundary)[0]
    assert len(inner) > 100
    assert np.abs(result.sphere_score[inner]).max() < 1e-12


def test_sphere_score_is_the_curvature_sum_over_the_ball():
    vertices, faces = ellipsoid(3)
    result = score_mesh(vertices, faces, 0.5)
    expected = np.array([result.gauss_curvature[result.ball(p)].sum() for p in range(len(vertices))])
    assert np.abs(result.sphere_score - expected).max() < 1e-12


# ----------------------------------------------------------------------------- balls

@pytest.mark.parametrize("hop_distance", ["vertices", "edges"])
@pytest.mark.parametrize("radius", [0.05, 0.2, 0.45, 1.0, 3.0])
def test_hop_balls_match_networkx_breadth_first_search(radius, hop_distance):
    vertices, faces = ellipsoid(2)
    result = score_mesh(vertices, faces, radius, hop_distance=hop_distance)
    graph = mesh_graph(vertices, faces)
    # the paper counts the vertices of a path, p included: k edges are k + 1 vertices
    hops = int(np.floor(radius / result.mean_edge_length * (1 + 1e-12))) - (hop_distance == "vertices")
    assert result.max_hops == max(hops, 0)
    for p in range(len(vertices)):
        expected = sorted(nx.single_source_shortest_path_length(graph, p, cutoff=hops))
        assert np.array_equal(result.ball(p), expected), p
    assert np.array_equal(result.ball_sizes, [len(result.ball(p)) for p in range(len(vertices))])


@pytest.mark.parametrize("mesh, hops", [(lambda: ellipsoid(2), 3), (lambda: ellipsoid(2), 40),
                                         (lambda: torus(24, 12), 7), (lambda: ellipsoid(4), 9),
                                         (lambda: ellipsoid(4), 0)],
                         ids=["ellipsoid-3", "ellipsoid-whole", "torus-7", "many-clusters-9", "many-clusters-0"])
def test_compiled_hop_balls_equal_the_numpy_growth(mesh, hops):
    """hop_balls' compiled growth gives the numpy reference's arrays bit for bit, on one
    cluster and (a 2,562-vertex mesh) on many clusters in several regions."""
    from geocage.scores import geodesic

    vertices, faces = mesh()
    graph = geodesic.mesh_graph(vertices, faces)
    hop_balls = geodesic.hop_balls
    fast, slow = hop_balls(graph, vertices, hops), hop_balls(graph, vertices, hops, compiled=False)
    for name in ("cluster_of", "bit_of", "sources", "ptr", "vertex", "words"):
        a, b = getattr(fast, name), getattr(slow, name)
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), name
    assert fast.n_clusters == (1 if len(vertices) <= 1024 else -(-len(vertices) // 256))


def test_hop_radius_exactly_on_a_hop_includes_that_hop():
    vertices, faces = sphere(2)
    ell = score_mesh(vertices, faces, 1.0).mean_edge_length
    graph = mesh_graph(vertices, faces)
    result = score_mesh(vertices, faces, 3 * ell, hop_distance="edges")
    assert np.array_equal(result.ball(0), sorted(nx.single_source_shortest_path_length(graph, 0, cutoff=3)))
    # counting vertices, r = 3 mean edges reaches paths of 3 vertices: 2 edges
    result = score_mesh(vertices, faces, 3 * ell)
    assert np.array_equal(result.ball(0), sorted(nx.single_source_shortest_path_length(graph, 0, cutoff=2)))


def test_counting_vertices_a_ball_smaller_than_two_edges_is_its_centre():
    vertices, faces = sphere(2)
    ell = score_mesh(vertices, faces, 1.0).mean_edge_length
    for radius in (0.5 * ell, ell, 1.99 * ell):
        result = score_mesh(vertices, faces, radius)
        assert result.max_hops == 0 and (result.ball_sizes == 1).all(), radius
        assert np.array_equal(result.ball(7), [7])
    assert (score_mesh(vertices, faces, 2 * ell).ball_sizes > 1).all()


@pytest.mark.parametrize("radius", [0.1, 0.4])
def test_edge_balls_match_networkx_dijkstra(radius):
    vertices, faces = ellipsoid(2)
    result = score_mesh(vertices, faces, radius, geodesic="edges")
    graph = mesh_graph(vertices, faces)
    for p in range(len(vertices)):
        distance = nx.single_source_dijkstra_path_length(graph, p, weight="length")
        expected = sorted(q for q, d in distance.items() if d <= radius * (1 + 1e-12))
        assert np.array_equal(result.ball(p), expected), p


def test_heat_balls_match_potpourri3d():
    import potpourri3d as pp3d

    vertices, faces = ellipsoid(2)
    result = score_mesh(vertices, faces, 0.4, geodesic="heat")
    solver = pp3d.MeshHeatMethodDistanceSolver(vertices, faces)
    for p in range(0, len(vertices), 7):
        distance = solver.compute_distance(p)
        expected = np.nonzero(distance <= 0.4 * (1 + 1e-12))[0]
        assert np.array_equal(result.ball(p), np.union1d(expected, [p])), p


@pytest.mark.parametrize("geodesic", ["hops", "edges", "heat"])
def test_balls_grow_and_nest_with_radius(geodesic):
    vertices, faces = ellipsoid(2)
    radii = [0.05, 0.15, 0.3, 0.6, 1.2, 2.5]
    results = [score_mesh(vertices, faces, r, geodesic=geodesic) for r in radii]
    for small, large in zip(results, results[1:]):
        assert (small.ball_sizes <= large.ball_sizes).all()
        for p in range(len(vertices)):
            assert np.isin(small.ball(p), large.ball(p)).all()
    assert results[0].ball_sizes.min() >= 1 and results[-1].ball_sizes.max() == len(vertices)


def test_hop_and_edge_balls_agree_on_an_equilateral_mesh():
    vertices, faces = sphere(4)
    hops = score_mesh(vertices, faces, 1.0, hop_distance="edges").ball_sizes
    edges = score_mesh(vertices, faces, 1.0, geodesic="edges").ball_sizes
    ratio = hops / edges
    assert abs(ratio.mean() - 1) < 0.02 and np.abs(ratio - 1).max() < 0.10
    # counting a path's vertices (the paper) takes one ring off every hop ball
    assert (score_mesh(vertices, faces, 1.0).ball_sizes < hops).all()


def test_heat_balls_match_true_geodesic_balls_and_edge_metrics_are_smaller():
    """Heat distances are geodesic distances (within a few percent on the icosphere).
    Edge paths zig-zag (up to 2/sqrt(3) longer on a triangular lattice), so hop and edge
    balls are 10-20 % smaller than the geodesic ball; they do *not* agree with heat
    within a few percent, and this test pins the size of that gap."""
    vertices, faces = sphere(3)
    exact = (np.arccos(np.clip(vertices @ vertices.T, -1, 1)) <= 1.0).sum(axis=1)
    heat = score_mesh(vertices, faces, 1.0, geodesic="heat").ball_sizes
    assert np.abs(heat / exact - 1).max() < 0.05
    for geodesic in ("hops", "edges"):
        ratio = score_mesh(vertices, faces, 1.0, geodesic=geodesic, hop_distance="edges").ball_sizes / exact
        assert 0.75 < ratio.mean() < 0.9 and ratio.max() <= 1.0
    ratio = score_mesh(vertices, faces, 1.0, hop_distance="vertices").ball_sizes / exact
    assert 0.55 < ratio.mean() < 0.75


def test_balls_stay_in_their_component():
    v, f = sphere(2)
    vertices = np.concatenate([v, v + [3.0, 0.0, 0.0]])
    faces = np.concatenate([f, f + len(v)])
    for geodesic in ("hops", "edges", "heat"):
        result = score_mesh(vertices, faces, 10.0, geodesic=geodesic)
        assert (result.ball_sizes == len(v)).all()
        assert np.array_equal(result.ball(0), np.arange(len(v)))
        assert np.array_equal(result.ball(len(v) + 5), np.arange(len(v), 2 * len(v)))
        assert np.abs(result.sphere_score - 4 * np.pi).max() < GB_TOL


# ----------------------------------------------------------------------------- moments

def test_centres_and_axes_match_numpy():
    vertices, faces = ellipsoid(3)
    result = score_mesh(vertices, faces, 0.5)
    for p in range(0, len(vertices), 3):
        points = vertices[result.ball(p)]
        assert np.abs(result.centre(p) - points.mean(axis=0)).max() < 1e-12
        values, vectors = np.linalg.eigh(np.cov(points.T, bias=True))
        axis = result.axis(p)
        assert abs(np.linalg.norm(axis) - 1) < 1e-12
        assert axis[np.abs(axis).argmax()] > 0  # the sign convention
        if values[2] - values[1] > 1e-3 * values[2]:
            assert abs(abs(axis @ vectors[:, 2]) - 1) < 1e-9, p


@pytest.mark.parametrize("case", ["one-whole", "two-whole", "one-of-two-whole", "none-whole", "many-clusters"])
def test_moments_and_axes_of_whole_clusters_equal_the_full_product(case):
    """ball_moments and principal_axes given the face components (a cluster whose every
    ball is its whole component: one product column per component, one decomposition per
    component) give the full product's and per-row decomposition's bits, and the shortcut is
    taken exactly where every ball of the cluster is whole."""
    from geocage.scores import geodesic
    from geocage.scores.scoring import _balls, _surface

    v, f = ellipsoid(2)
    small_v, small_f = sphere(1)
    vertices, faces, radius = {
        "one-whole": (v, f, 10.0),
        "two-whole": (np.concatenate([v, small_v + 3.0]), np.concatenate([f, small_f + len(v)]), 10.0),
        "one-of-two-whole": (np.concatenate([v, small_v * 0.1 + 3.0]), np.concatenate([f, small_f + len(v)]), 1.5),
        "none-whole": (v, f, 0.5),
        "many-clusters": (*ellipsoid(4), 10.0),
    }[case]
    surface = _surface(vertices, faces)
    labels = surface.components[1]
    balls, _ = _balls(surface.graph, vertices, surface.faces, radius, "hops", "vertices")
    full = geodesic.ball_moments(balls, vertices, surface.curvature)
    fast = geodesic.ball_moments(balls, vertices, surface.curvature, labels)
    for a, b in zip(full, fast):
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
    assert geodesic.principal_axes(full[3]).tobytes() == geodesic.principal_axes(full[3], labels).tobytes()
    whole = full[0] == np.bincount(labels)[labels]
    shortcut = [geodesic.whole_cluster_columns(balls, c, labels, np.bincount(labels)) is not None for c in range(balls.n_clusters)]
    expected = [bool(whole[balls.sources[c][balls.sources[c] >= 0]].all()) for c in range(balls.n_clusters)]
    assert shortcut == expected
    assert all(shortcut) == any(shortcut) == (case in ("one-whole", "two-whole", "many-clusters"))
    if case == "one-of-two-whole":  # one cluster holds both components: the small one is whole, the other not
        assert whole.any() and not whole.all()


# ----------------------------------------------------------------------------- winding

def test_winding_around_a_thin_capsule_is_two_pi():
    vertices, faces = capsule()
    result = score_mesh(vertices, faces, 0.5)
    middle = np.nonzero(np.abs(vertices[:, 2]) < 0.2)[0]
    assert len(middle) > 50
    assert np.abs(result.winding[middle] - TWO_PI).max() < 1e-12
    assert all(result.path_closed(p) for p in middle)
    assert np.abs(result.winding_swept[middle] - TWO_PI).max() < 1e-9
    assert np.abs(np.abs(result.axes[middle, 2]) - 1).max() < 0.01  # the capsule's long axis


def test_open_winding_on_a_cylinder_equals_the_swept_angle():
    """A ball that does not quite wrap the capsule: its path is an arc, monotone in angle,
    so the endpoint formula 2 pi - Angle(a, b) is the swept angle."""
    vertices, faces = capsule()
    result = score_mesh(vertices, faces, 0.35, winding="swept", ranking="paper")
    middle = np.nonzero((np.abs(vertices[:, 2]) < 0.2) & (result.winding_endpoints < TWO_PI - 1e-6))[0]
    assert len(middle) > 10
    assert (result.winding[middle] > np.pi).all()
    assert np.abs(result.winding_endpoints[middle] - result.winding_swept[middle]).max() < 1e-9
    assert result.winding is result.winding_swept
    holdable = score_mesh(vertices, faces, 0.35, winding="swept")  # open paths keep their method's W
    assert np.array_equal(holdable.winding[middle], result.winding_swept[middle])


def test_winding_on_a_flat_plate_is_pi():
    vertices, faces = triangle_grid()
    result = score_mesh(vertices, faces, 0.3)
    inner = [p for p in range(len(vertices)) if not result.boundary[result.ball(p)].any()]
    assert np.abs(result.winding[inner] - np.pi).max() < 1e-9


def test_winding_values_are_in_range():
    vertices, faces = double_torus()
    result = score_mesh(vertices, faces, 0.5)
    assert ((result.winding >= np.pi - 1e-12) & (result.winding <= TWO_PI + 1e-12)).all()
    assert ((result.winding_swept >= 0) & (result.winding_swept <= TWO_PI + 1e-12)).all()
    assert np.isfinite(result.winding).all() and np.isfinite(result.winding_swept).all()


def _height(x, z, a):
    return (x[0] - z[0]) * a[0] + (x[1] - z[1]) * a[1] + (x[2] - z[2]) * a[2]


class _RefBall(NamedTuple):
    """One ball as the reference sees it.

    Attributes
    ----------
    vertices : (n, 3) float64
    faces : list of (int, int, int), all the mesh's faces.
    d : dict, ball vertex -> height over the plane (float).
    positive : dict, ball vertex -> d >= 0.
    submesh : set of int, faces with all three vertices in the ball.
    half : dict, (u, w) -> the face holding half-edge u -> w.
    centre, axis : (3,) float64, Z and A.
    """

    vertices: np.ndarray
    faces: list
    d: dict
    positive: dict
    submesh: set
    half: dict
    centre: np.ndarray
    axis: np.ndarray


def reference_winding(vertices, faces, ball, centre, axis, p):
    """The module doc's P_r(p) and W_r(p), one centre at a time in plain Python.

    Returns (endpoints, swept, closed, path) or None when the ball has no crossing face.
    """
    inside = set(int(v) for v in ball)
    d = {v: _height(vertices[v], centre, axis) for v in inside}
    positive = {v: d[v] >= 0 for v in inside}
    faces = [tuple(int(v) for v in f) for f in faces]
    submesh = {i for i, f in enumerate(faces) if all(v in inside for v in f)}
    crossing = {i for i in submesh if len({positive[v] for v in faces[i]}) == 2}
    if not crossing:
        return None
    half = {(f[k], f[(k + 1) % 3]): i for i, f in enumerate(faces) for k in range(3)}
    b = _RefBall(vertices, faces, d, positive, submesh, half, centre, axis)
    seed = _reference_seed(b, inside, crossing, p)
    chain, closed = _reference_chain(b, seed)
    sweep = 0.0
    for i in chain:
        exit_k, entry_k = _ref_slots(b, i)
        sweep += _ref_signed_angle(b, _ref_crossing_point(b, *_ref_edge(b, i, exit_k)),
                                   _ref_crossing_point(b, *_ref_edge(b, i, entry_k)))
    if closed:
        endpoints = TWO_PI
    else:
        first = _ref_crossing_point(b, *_ref_edge(b, chain[0], _ref_slots(b, chain[0])[0])) - centre
        last = _ref_crossing_point(b, *_ref_edge(b, chain[-1], _ref_slots(b, chain[-1])[1])) - centre
        first, last = first - (first @ axis) * axis, last - (last @ axis) * axis
        endpoints = TWO_PI - np.arctan2(np.linalg.norm(np.cross(first, last)), first @ last)
    path = ([_ref_nearer(b, *_ref_edge(b, chain[0], _ref_slots(b, chain[0])[0]))]
            + [_ref_nearer(b, *_ref_edge(b, i, _ref_slots(b, i)[1])) for i in chain])
    path = [v for k, v in enumerate(path) if k == 0 or v != path[k - 1]]
    return endpoints, min(abs(sweep), TWO_PI), closed, path


def _reference_seed(b: _RefBall, inside: set, crossing: set, p: int) -> int:
    """The seed face: descend |d| from p to a vertex with a crossing face, else the
    crossing face whose centroid is nearest to x_p."""
    around, neighbours = {}, {}
    for i, f in enumerate(b.faces):
        for k in range(3):
            around.setdefault(f[k], []).append(i)
            neighbours.setdefault(f[k], set()).update({f[(k + 1) % 3], f[(k + 2) % 3]})
    q, seed = p, None
    while seed is None:
        here = [i for i in around.get(q, []) if i in crossing]
        if here:
            seed = min(here)
            break
        options = [(abs(b.d[u]), u) for u in neighbours.get(q, ()) if u in inside]
        if options and min(options)[0] < abs(b.d[q]):
            q = min(options)[1]
            continue
        gaps = [(np.linalg.norm(b.vertices[list(b.faces[i])].mean(axis=0) - b.vertices[p]), i)
                for i in sorted(crossing)]
        seed = min(gaps)[1]
    return seed


def _reference_chain(b: _RefBall, seed: int) -> tuple[list, bool]:
    """The chain of crossing faces through the seed, in path order, and whether it closes."""
    chain, closed = [seed], False
    while True:  # forward across entry edges
        u, w = _ref_edge(b, chain[-1], _ref_slots(b, chain[-1])[1])
        following = b.half.get((w, u))
        if following is None or following not in b.submesh:
            break
        if following == seed:
            closed = True
            break
        chain.append(following)
    while not closed:  # backward across exit edges
        u, w = _ref_edge(b, chain[0], _ref_slots(b, chain[0])[0])
        before = b.half.get((w, u))
        if before is None or before not in b.submesh:
            break
        chain.insert(0, before)
    return chain, closed


def _ref_slots(b: _RefBall, i: int) -> tuple[int, int]:
    """Face i's exit (+ to -) and entry (- to +) edge slots."""
    sides = [b.positive[v] for v in b.faces[i]]
    exit_k = next(k for k in range(3) if sides[k] and not sides[(k + 1) % 3])
    entry_k = next(k for k in range(3) if not sides[k] and sides[(k + 1) % 3])
    return exit_k, entry_k


def _ref_edge(b: _RefBall, i: int, k: int) -> tuple[int, int]:
    """Edge k of face i, (u, w)."""
    return b.faces[i][k], b.faces[i][(k + 1) % 3]


def _ref_crossing_point(b: _RefBall, u: int, w: int) -> np.ndarray:
    """Where edge (u, w) meets the plane; (3,) float64."""
    gap = b.d[u] - b.d[w]
    t = min(max(b.d[u] / gap, 0.0), 1.0) if gap != 0 else 0.5
    return b.vertices[u] + t * (b.vertices[w] - b.vertices[u])


def _ref_nearer(b: _RefBall, u: int, w: int) -> int:
    """The end of (u, w) nearer to the plane, lower index on a tie."""
    return min((abs(b.d[u]), u), (abs(b.d[w]), w))[1]


def _ref_signed_angle(b: _RefBall, x: np.ndarray, y: np.ndarray) -> float:
    """Signed angle at Z from point x to point y about A."""
    u, v = x - b.centre, y - b.centre
    return np.arctan2(np.cross(u, v) @ b.axis, u @ v)


def same_loop(a, b) -> bool:
    """Two closed vertex paths (first vertex repeated last) are the same cycle, same direction."""
    a, b = list(a)[:-1], list(b)[:-1]
    if len(a) != len(b) or b[0] not in a:
        return False
    start = a.index(b[0])
    return a[start:] + a[:start] == b


@pytest.mark.parametrize("mesh, radius", [(lambda: ellipsoid(2), 0.25), (lambda: ellipsoid(2), 0.6),
                                          (lambda: ellipsoid(2), 1.4), (bumpy_sphere, 10.0),
                                          (lambda: torus(24, 12), 0.5), (lambda: torus(24, 12), 1.2)],
                         ids=["ellipsoid-0.25", "ellipsoid-0.6", "ellipsoid-1.4", "bumpy-sphere-whole",
                              "torus-0.5", "torus-1.2"])
def test_winding_matches_the_reference(mesh, radius, monkeypatch):
    vertices, faces = mesh()
    stalls = []
    nearest = winding._nearest_crossing_faces
    monkeypatch.setattr(winding, "_nearest_crossing_faces", lambda centre, *a, **k: stalls.append(len(centre))
                        or nearest(centre, *a, **k))
    result = score_mesh(vertices, faces, radius, hop_distance="edges", ranking="paper")
    graph = mesh_graph(vertices, faces)
    hops = int(np.floor(radius / result.mean_edge_length * (1 + 1e-12)))
    n_closed = 0
    for p in range(len(vertices)):
        ball = sorted(nx.single_source_shortest_path_length(graph, p, cutoff=hops))
        expected = reference_winding(vertices, faces, ball, result.centres[p], result.axes[p], p)
        if expected is None:
            assert result.winding[p] == np.pi and result.winding_swept[p] == 0 and len(result.path(p)) == 0
            continue
        endpoints, swept, closed, path = expected
        assert result.path_closed(p) == closed, p
        assert abs(result.winding[p] - endpoints) < 1e-9, p
        assert abs(result.winding_swept[p] - swept) < 1e-9, p
        if closed:  # the same loop; where it starts is the seed face, which ties on this symmetric torus
            assert same_loop(result.path(p), path), p
        else:
            assert np.array_equal(result.path(p), path), p
        n_closed += closed
    if radius == 10.0:
        assert sum(stalls) > 0  # the descent stalls on a whole-mesh ball: the fallback is covered
    if radius == 1.2:
        assert n_closed > 0  # loops around the torus tube


def test_paths_are_edge_paths_inside_the_ball():
    vertices, faces = double_torus()
    result = score_mesh(vertices, faces, 0.4)
    edges = {tuple(sorted(e)) for e in trimesh.Trimesh(vertices, faces, process=False).edges_unique}
    for p in range(0, len(vertices), 5):
        path = result.path(p)
        assert len(path) >= 2
        assert np.isin(path, result.ball(p)).all()
        assert all(tuple(sorted((int(a), int(b)))) in edges for a, b in zip(path, path[1:]))
        assert (path[0] == path[-1]) == result.path_closed(p)


# ----------------------------------------------------------------------------- concavity and ranking

def test_concave_centres_are_excluded_from_best_sphere():
    vertices, faces = dented_sphere()
    result = score_mesh(vertices, faces, 0.4)
    bowl = np.nonzero((vertices[:, 2] > 0) & (vertices[:, 2] < 0.75)
                      & (np.linalg.norm(vertices[:, :2], axis=1) < 0.3))[0]  # inside the dent, off its rim
    assert len(bowl) > 5 and result.concave[bowl].all()
    assert not result.concave[vertices[:, 2] < 0.3].any()  # the sphere away from the dent (z >= 0.4)
    ranking = result.best_sphere()
    assert not result.concave[ranking].any()
    assert np.array_equal(np.sort(ranking), np.nonzero(~result.concave)[0])


def test_concavity_does_not_depend_on_face_orientation():
    vertices, faces = dented_sphere()
    outward = score_mesh(vertices, faces, 0.4)
    inward = score_mesh(vertices, faces[:, ::-1], 0.4)
    assert np.array_equal(outward.concave, inward.concave)
    assert np.abs(outward.normals - inward.normals).max() < 1e-12
    assert outward.inconsistent_edges == inward.inconsistent_edges == 0
    flipped = faces.copy()
    flipped[0] = flipped[0, ::-1]
    assert score_mesh(vertices, flipped, 0.4).inconsistent_edges == 3
    assert not score_mesh(*sphere(3), 0.4).concave.any()


def _assert_ranked(score, ranking):
    key = np.rint(score[ranking] / SCORE_TIE_TOL)
    assert (np.diff(key) <= 0).all()
    tied = np.diff(key) == 0
    assert (np.diff(ranking)[tied] > 0).all()


def test_paper_rankings_descend_and_break_ties_by_index():
    vertices, faces = sphere(3)
    result = score_mesh(vertices, faces, 4.0, ranking="paper")  # every ball is the sphere: S = 4 pi for all
    assert np.array_equal(result.best_sphere(), np.arange(len(vertices)))
    assert np.array_equal(result.best_sphere(5), np.arange(5))
    vertices, faces = ellipsoid(3)
    result = score_mesh(vertices, faces, 0.5, ranking="paper")
    _assert_ranked(result.sphere_score, result.best_sphere())
    _assert_ranked(result.winding, result.best_circle())
    assert len(result.best_circle()) == len(vertices) and len(result.best_circle(0)) == 0
    grid = score_mesh(*triangle_grid(), 0.3, ranking="paper")  # many exact ties at W = pi
    _assert_ranked(grid.winding, grid.best_circle())


# ----------------------------------------------------------------------------- robustness

@pytest.mark.parametrize("geodesic", ["hops", "edges", "heat"])
def test_messy_mesh_gives_no_nan_and_the_same_scores(geodesic):
    clean_v, clean_f = ellipsoid(3)
    isolated = len(clean_v)
    vertices = np.concatenate([clean_v, [[5.0, 5.0, 5.0]]])
    faces = np.concatenate([clean_f, clean_f[:3][:, ::-1], clean_f[5:6], [[0, 0, 1]]])
    clean = score_mesh(clean_v, clean_f, 0.5, geodesic=geodesic)
    messy = score_mesh(vertices, faces, 0.5, geodesic=geodesic)
    assert messy.dropped_faces == {"degenerate": 1, "duplicate": 4}
    assert np.array_equal(messy.faces, clean_f)
    for name in ("gauss_curvature", "sphere_score", "winding", "winding_swept", "centres", "axes", "normals"):
        values = getattr(messy, name)
        assert np.isfinite(values).all(), name
    assert np.abs(messy.sphere_score[:isolated] - clean.sphere_score).max() < 1e-12
    assert np.abs(messy.winding[:isolated] - clean.winding).max() < 1e-9
    assert np.array_equal(messy.ball_sizes[:isolated], clean.ball_sizes)
    assert messy.gauss_curvature[isolated] == 0 and messy.sphere_score[isolated] == 0
    assert np.array_equal(messy.ball(isolated), [isolated]) and messy.ball_sizes[isolated] == 1
    assert messy.winding[isolated] == np.pi and messy.winding_swept[isolated] == 0
    assert len(messy.path(isolated)) == 0 and not messy.concave[isolated]
    assert np.array_equal(messy.centre(isolated), [5.0, 5.0, 5.0])
    assert all(isolated not in messy.ball(p) for p in range(isolated))
    # ball_faces index the faces as passed in
    assert np.array_equal(messy.ball_faces(0), clean.ball_faces(0))


def test_non_manifold_edge_gives_no_nan():
    v, f = ellipsoid(2)
    a, b = f[0, 0], f[0, 1]
    vertices = np.concatenate([v, [v[a] + v[b]]])  # a fin on edge (a, b): three faces meet there
    faces = np.concatenate([f, [[a, b, len(v)]]])
    result = score_mesh(vertices, faces, 0.6)
    for name in ("gauss_curvature", "sphere_score", "winding", "winding_swept", "centres", "axes", "normals"):
        assert np.isfinite(getattr(result, name)).all(), name
    assert result.boundary[[a, b, len(v)]].all()
    assert ((result.winding >= np.pi) & (result.winding <= TWO_PI)).all()


@pytest.mark.parametrize("geodesic", ["hops", "edges", "heat"])
def test_open_mesh_gives_no_nan(geodesic):
    vertices, faces = sphere(3)
    keep = vertices[faces].mean(axis=1)[:, 2] < 0.3  # a bowl with a boundary rim
    result = score_mesh(vertices, faces[keep], 0.6, geodesic=geodesic)
    for name in ("gauss_curvature", "sphere_score", "winding", "winding_swept", "centres", "axes", "normals"):
        assert np.isfinite(getattr(result, name)).all(), name
    used = np.unique(faces[keep])
    assert result.boundary[used].any()
    assert abs(result.gauss_curvature[used].sum() - TWO_PI) < GB_TOL  # a disc: chi = 1


def test_result_queries():
    vertices, faces = ellipsoid(2)
    result = score_mesh(vertices, faces, 0.4, hop_distance="edges")
    ball = result.ball(7)
    assert 7 in ball and (np.diff(ball) > 0).all()
    submesh = result.ball_faces(7)
    assert np.isin(faces[submesh], ball).all()
    outside = np.setdiff1d(np.arange(len(faces)), submesh)
    assert not np.isin(faces[outside], ball).all(axis=1).any()
    assert result.radius == 0.4 and result.geodesic == "hops" and result.winding_method == "endpoints"
    assert result.axes.shape == (len(vertices), 3) and result.centres.shape == (len(vertices), 3)
    for bad in (-1, len(vertices), 2.0, True, "3"):
        with pytest.raises(ValueError, match="p must be a vertex index"):
            result.ball(bad)
    with pytest.raises(ValueError, match="n must be None or an int >= 0"):
        result.best_sphere(-1)
    summary = result.summary()
    assert summary["vertices"] == len(vertices) and summary["max_hops"] == result.max_hops >= 1
    assert summary["ball_size"]["max"] == result.ball_sizes.max()


@pytest.mark.parametrize("vertices, faces, radius, kwargs, message", [
    (np.zeros((4, 2)), [[0, 1, 2]], 1.0, {}, r"vertices must be \(n, 3\) float .* got shape \(4, 2\)"),
    (np.zeros((0, 3)), [[0, 1, 2]], 1.0, {}, r"vertices must be \(n, 3\) float .* got shape \(0, 3\)"),
    (np.array([["a", "b", "c"]] * 3), [[0, 1, 2]], 1.0, {}, r"vertices must be \(n, 3\) float, got dtype <U1"),
    (np.eye(3) * (1 + 0j), [[0, 1, 2]], 1.0, {}, "got dtype complex128"),
    ([[0, 0, 0], [1, 0, np.nan], [0, 1, 0]], [[0, 1, 2]], 1.0, {}, r"vertices must be finite, .* first row 1"),
    ([[0, 0, 0], [1, 0, 0], [0, np.inf, 0]], [[0, 1, 2]], 1.0, {}, "vertices must be finite"),
    (np.eye(3), [[0, 1, 2, 0]], 1.0, {}, r"faces must be \(m, 3\) int .* got shape \(1, 4\)"),
    (np.eye(3), np.zeros((0, 3), dtype=int), 1.0, {}, r"faces must be \(m, 3\) int with m >= 1"),
    (np.eye(3), [[0.0, 1.0, 2.0]], 1.0, {}, r"faces must be \(m, 3\) int, got dtype float64"),
    (np.eye(3), [[0, 1, 3]], 1.0, {}, r"faces must index vertices 0..2, got indices from 0 to 3"),
    (np.eye(3), [[-1, 1, 2]], 1.0, {}, "faces must index vertices 0..2, got indices from -1"),
    (np.eye(3), [[0, 0, 1]], 1.0, {}, "at least one triangle with three distinct vertices"),
    (np.zeros((3, 3)), [[0, 1, 2]], 1.0, {}, "mean edge length of 0"),
    (np.eye(3), [[0, 1, 2]], 0.0, {}, "radius must be finite and > 0, got 0.0"),
    (np.eye(3), [[0, 1, 2]], -2, {}, "radius must be finite and > 0, got -2"),
    (np.eye(3), [[0, 1, 2]], np.nan, {}, "radius must be finite and > 0, got nan"),
    (np.eye(3), [[0, 1, 2]], np.inf, {}, "radius must be finite and > 0, got inf"),
    (np.eye(3), [[0, 1, 2]], "1", {}, "radius must be a real number > 0, got '1'"),
    (np.eye(3), [[0, 1, 2]], True, {}, "radius must be a real number > 0, got True"),
    (np.eye(3), [[0, 1, 2]], 1.0, {"geodesic": "dijkstra"},
     r"geodesic must be one of \('hops', 'edges', 'heat'\), got 'dijkstra'"),
    (np.eye(3), [[0, 1, 2]], 1.0, {"winding": "solid"},
     r"winding must be one of \('endpoints', 'swept'\), got 'solid'"),
    (np.eye(3), [[0, 1, 2]], 1.0, {"slip_cone": 90}, r"slip_cone must be a number of degrees in \[0, 90\), got 90"),
    (np.eye(3), [[0, 1, 2]], 1.0, {"slip_cone": -5.0}, r"slip_cone must be .* got -5.0"),
    (np.eye(3), [[0, 1, 2]], 1.0, {"slip_cone": "60"}, r"slip_cone must be .* got '60'"),
])
def test_bad_inputs_raise_clear_errors(vertices, faces, radius, kwargs, message):
    with pytest.raises(ValueError, match=message):
        score_mesh(vertices, faces, radius, **kwargs)


def test_single_triangle_and_integer_input():
    result = score_mesh(np.eye(3, dtype=int), np.array([[0, 1, 2]], dtype=np.int32), 10.0)
    assert abs(result.gauss_curvature.sum() - TWO_PI) < GB_TOL
    assert (result.ball_sizes == 3).all() and np.isfinite(result.winding).all()


def _paths_of(vertices, faces, radius, compiled):
    from geocage.scores import scoring
    from geocage.scores.geodesic import ball_moments, principal_axes

    vertices, faces, radius = scoring.check_inputs(vertices, faces, radius, "hops", "endpoints")
    surface = scoring._surface(vertices, faces)
    balls, _ = scoring._balls(surface.graph, vertices, surface.faces, radius, "hops", "vertices")
    sizes, _, centres, covariances = ball_moments(balls, vertices, surface.curvature)
    twins, slots = winding.face_twins(surface.faces, len(vertices))
    label = surface.components[1]
    whole = sizes == np.bincount(label)[label]  # as score_mesh passes it: grouped walks where balls are whole
    return winding.winding_paths(vertices, surface.faces, twins, slots, balls, surface.graph.neighbours, centres,
                                 principal_axes(covariances), compiled=compiled, whole=whole if compiled else None)


@pytest.mark.parametrize("mesh, radius, loops", [(lambda: ellipsoid(2), 0.6, False), (bumpy_sphere, 10.0, True),
                                                 (lambda: torus(24, 12), 1.2, False),
                                                 (lambda: torus(24, 12), 1.6, True),
                                                 (lambda: double_torus(), 1.2, True),
                                                 (lambda: double_torus(), 3.0, True)],
                         ids=["ellipsoid", "bumpy-sphere-whole", "torus-open", "torus-loops", "double-torus",
                              "double-torus-whole"])
def test_compiled_walk_equals_the_numpy_walk(mesh, radius, loops, monkeypatch):
    vertices, faces = mesh()
    stalls = []
    nearest = winding._nearest_crossing_faces
    monkeypatch.setattr(winding, "_nearest_crossing_faces", lambda centre, *a, **k: stalls.append(len(centre))
                        or nearest(centre, *a, **k))
    grouped = []
    groups = winding.walk_groups
    monkeypatch.setattr(winding, "walk_groups", lambda *a: grouped.append(int((groups(*a) >= 0).sum()))
                        or groups(*a))
    compiled, reference = _paths_of(vertices, faces, radius, True), _paths_of(vertices, faces, radius, False)
    for name in reference.__dataclass_fields__:
        a, b = getattr(reference, name), getattr(compiled, name)
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), name
    assert reference.closed.any() == loops  # closed loops are compared where the case has them
    if radius >= 3.0:  # every ball is the whole object: the walks were replayed from traced pieces
        assert grouped and grouped[0] > 0.9 * len(vertices)
    if radius == 10.0:
        assert stalls and stalls[0] == stalls[1] > 0  # both walks stalled on the same centres


@pytest.mark.parametrize("radius", [1.0, 10.0], ids=["part", "whole"])
def test_compiled_walk_equals_the_numpy_walk_on_open_and_inconsistent_meshes(radius, monkeypatch):
    """Chains that end at holes and at inconsistently oriented edges; at radius 10 every ball
    is its whole component, so the compiled walk replays the pieces it traced once per plane."""
    vertices, faces = torus(16, 8)
    open_faces = faces[np.arange(len(faces)) % 7 != 0]            # holes: chains end at boundaries
    flipped = faces.copy()
    flipped[::5] = flipped[::5, ::-1]                              # inconsistently oriented edges
    grouped = []
    groups = winding.walk_groups
    monkeypatch.setattr(winding, "walk_groups", lambda *a: grouped.append(int((groups(*a) >= 0).sum()))
                        or groups(*a))
    for f in (open_faces, flipped):
        kept = np.unique(f)
        compiled, reference = _paths_of(vertices, f, radius, True), _paths_of(vertices, f, radius, False)
        for name in reference.__dataclass_fields__:
            assert getattr(reference, name).tobytes() == getattr(compiled, name).tobytes(), name
        assert len(kept) and len(reference.vertex)
        assert (~reference.closed).any()  # open chains were compared
    assert (min(grouped) > 100) if radius == 10.0 else (max(grouped) == 0)


def test_kept_freed_memory_spares_repeated_scoring_its_page_faults():
    """With glibc's thresholds raised as the pipeline's workers raise them
    (geocage.workflow.memory), repeated score_mesh calls reuse the pages they freed: almost
    no page faults in the median call, where glibc's defaults fault thousands of pages in
    afresh on every call (a 2,562-vertex sphere at scale 1; each in a fresh process). The
    median of five calls, not their mean: on a loaded machine an occasional call faults one
    array in afresh even with the memory kept (CI once saw 865 faults in one of five calls,
    none in the others)."""
    import subprocess
    import sys

    code = ("import sys, resource, numpy as np, trimesh; from geocage.workflow.memory import keep_freed_memory; "
            "from geocage.scores.scoring import score_mesh; print(keep_freed_memory() if sys.argv[1] == 'kept' "
            "else 'defaults'); m = trimesh.creation.icosphere(4)\n"
            "for _ in range(3): score_mesh(m.vertices, m.faces, np.pi)\n"
            "for _ in range(5):\n"
            "    f = resource.getrusage(resource.RUSAGE_SELF).ru_minflt\n"
            "    score_mesh(m.vertices, m.faces, np.pi)\n"
            "    print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f)")
    faults = {}
    for mode in ("kept", "defaults"):
        out = subprocess.run([sys.executable, "-c", code, mode], capture_output=True, text=True,
                             check=True).stdout.split()
        faults[mode] = float(np.median([float(x) for x in out[1:6]]))
        if mode == "kept" and sys.platform.startswith("linux"):
            assert out[0] == "True"
    if sys.platform.startswith("linux"):
        assert faults["kept"] < 50 and faults["defaults"] > 20 * max(faults["kept"], 1.0), faults
