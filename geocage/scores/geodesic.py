"""Approximate geodesic balls G_r(p) of every vertex of a triangle mesh, bit-packed.

A ball is the set of vertices q with dist(p, q) <= r for one of three distances:

``hops``   number of edges on the shortest edge path times the mean edge length
           (the paper's choice, Sec. IV-B); computed exactly by breadth-first search;
``edges``  length of the shortest edge path (Dijkstra on edge lengths);
``heat``   heat-method geodesic distance (potpourri3d), per connected component.

Coordinates and radii are in object units (the pipeline normalises every object to
bounding radius 1). Balls never leave the connected component of their centre; a
vertex in no face is alone in its own ball.

Representation
--------------
Every vertex is the centre of one ball. Centres are grouped into *clusters* of
``64 * n_words`` vertices that are close in space (consecutive in Morton order). A
cluster owns a *region*: the sorted union of the balls of its centres. For every
region vertex one row of ``n_words`` uint64 words says, bit ``b`` per centre, which
of the cluster's balls contain it. At 20,000 vertices and ~1,700 vertices per ball
this is a few megabytes, where a sparse (n, n) membership matrix would hold
3.7e7 entries.

Breadth-first search runs on these words for all clusters at once: one step ORs
the words of a vertex's neighbours into its own word, so 64 balls grow per
machine operation, and only region vertices within the current hop count of
their cluster are touched.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numba
import numpy as np

from geocage.scores.curvature import edge_face_counts

WORD_BITS = 64
# Cluster size (in 64-bit words of centres) for large meshes; the measured optimum at
# 20,000 vertices (benchmarks/bench_scores.py). Meshes of up to SINGLE_CLUSTER_MAX
# vertices use one cluster holding every vertex.
CLUSTER_WORDS = 4
SINGLE_CLUSTER_MAX = 1024
# Bytes allowed for the dense (clusters x vertices) index maps built per group of clusters.
MAP_BYTES = 64 * 2**20
# A vertex at distance d is in the ball of radius r when d <= r * (1 + DIST_RTOL), so that
# r = k * mean edge length includes hop k despite rounding.
DIST_RTOL = 1e-12


@dataclass(frozen=True)
class MeshGraph:
    """The edge graph of a triangle mesh.

    Attributes
    ----------
    n_vertices : int
    edges : (e, 2) int64
        Unique undirected edges, ``edges[:, 0] < edges[:, 1]``, sorted.
    edge_lengths : (e,) float64
    neighbours : (n + 1, d + 1) int64
        Row ``v`` lists ``v`` itself, then its neighbours, padded with the sentinel ``n``;
        row ``n`` is all sentinel. ``d`` is the largest vertex degree.
    """

    n_vertices: int
    edges: np.ndarray
    edge_lengths: np.ndarray
    neighbours: np.ndarray

    @property
    def mean_edge_length(self) -> float:
        return float(self.edge_lengths.mean()) if len(self.edge_lengths) else 0.0


def mesh_graph(vertices: np.ndarray, faces: np.ndarray, edges: np.ndarray | None = None) -> MeshGraph:
    """Edge graph of a triangle mesh.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64, indices in [0, n), three distinct indices per face.
    edges : (e, 2) int64, optional
        The faces' unique edges as ``edge_face_counts`` gives them, if already known.
    """
    n = len(vertices)
    if edges is None:
        edges, _ = edge_face_counts(faces, n)
    lengths = np.linalg.norm(vertices[edges[:, 1]] - vertices[edges[:, 0]], axis=1)
    src = np.concatenate([edges[:, 0], edges[:, 1]])
    dst = np.concatenate([edges[:, 1], edges[:, 0]])
    order = np.argsort(src, kind="stable")
    src, dst = src[order], dst[order]
    degree = np.bincount(src, minlength=n)
    start = np.concatenate([[0], np.cumsum(degree)[:-1]])
    column = np.arange(len(src)) - start[src] + 1
    table = np.full((n + 1, int(degree.max(initial=0)) + 1), n, dtype=np.int64)
    table[np.arange(n), 0] = np.arange(n)
    table[src, column] = dst
    return MeshGraph(n, edges, lengths, table)


def face_components(faces: np.ndarray, n: int) -> tuple[int, np.ndarray]:
    """Connected components of the vertices through faces: count and (n,) int32 labels
    (scipy's numbering: by lowest vertex; a vertex in no face is its own component)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    rows = np.concatenate([faces[:, 0], faces[:, 0]])
    cols = np.concatenate([faces[:, 1], faces[:, 2]])
    return connected_components(csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)), directed=False)


def morton_order(vertices: np.ndarray, bits: int = 10) -> np.ndarray:
    """Vertex indices sorted along a Morton (Z-order) curve of their positions.

    vertices : (n, 3) float. Returns (n,) int64; ties keep index order.
    """
    low = vertices.min(axis=0)
    span = float((vertices.max(axis=0) - low).max()) or 1.0
    cells = np.minimum(((vertices - low) / span * 2**bits).astype(np.int64), 2**bits - 1)
    code = np.zeros(len(vertices), dtype=np.int64)
    for bit in range(bits):
        for axis in range(3):
            code |= ((cells[:, axis] >> bit) & 1) << (3 * bit + axis)
    return np.argsort(code, kind="stable")


def words_of(bits: np.ndarray, n_words: int) -> np.ndarray:
    """(k, b) bool -> (k, n_words) uint64: bit j of row i is bits[i, j] (b <= 64 * n_words)."""
    if bits.shape[1] != n_words * WORD_BITS:
        padded = np.zeros((len(bits), n_words * WORD_BITS), dtype=bool)
        padded[:, : bits.shape[1]] = bits
        bits = padded
    packed = np.packbits(bits, axis=1, bitorder="little")
    return np.ascontiguousarray(packed).view(np.uint64).reshape(len(bits), n_words)


def set_bits(words: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions of the set bits of a (k, w) uint64 array.

    Returns rows (s,) int64 and bits (s,) int64 (bit index ``64 * word + bit``), in
    row-major order (by row, then bit).
    """
    rows, cols = np.nonzero(words)
    if len(rows) == 0:
        return rows, cols
    bits = np.unpackbits(words[rows, cols].view(np.uint8).reshape(-1, 8), axis=1, bitorder="little")
    which, bit = np.nonzero(bits)
    return rows[which], cols[which] * WORD_BITS + bit


class BallSets:
    """Membership of every vertex's ball, packed per cluster of centres (see module doc).

    Attributes
    ----------
    n_vertices : int
    n_words : int
        uint64 words per region vertex; a cluster holds up to ``64 * n_words`` centres.
    cluster_of, bit_of : (n,) int64
        Cluster of each centre and its bit in the cluster's words.
    sources : (c, 64 * n_words) int64
        Centres of each cluster by bit, -1 where unused.
    ptr : (c + 1,) int64
        Region of cluster ``k`` is ``vertex[ptr[k]:ptr[k + 1]]`` (sorted).
    vertex : (t,) int64
    words : (t, n_words) uint64
    """

    def __init__(self, cluster_of, bit_of, sources, ptr, vertex, words):
        self.cluster_of = cluster_of
        self.bit_of = bit_of
        self.sources = sources
        self.ptr = ptr
        self.vertex = vertex
        self.words = words
        self.n_vertices = len(cluster_of)
        self.n_words = words.shape[1]
        self._node_map = None

    @property
    def n_clusters(self) -> int:
        return len(self.sources)

    def region(self, cluster: int) -> slice:
        return slice(int(self.ptr[cluster]), int(self.ptr[cluster + 1]))

    def members(self, p: int) -> np.ndarray:
        """Sorted vertex indices of the ball centred at vertex ``p``, (k,) int64."""
        cluster, bit = int(self.cluster_of[p]), int(self.bit_of[p])
        part = self.region(cluster)
        word = self.words[part, bit // WORD_BITS]
        inside = (word >> np.uint64(bit % WORD_BITS)) & np.uint64(1)
        return self.vertex[part][inside.astype(bool)]

    def node_map(self) -> np.ndarray:
        """(c, n) int32: row of region vertex v of cluster k in ``vertex``/``words``, or -1.

        Built on first use and kept; (n / (64 * n_words)) * n * 4 bytes.
        """
        if self._node_map is None:
            table = np.full((self.n_clusters, self.n_vertices), -1, dtype=np.int32)
            cluster = np.repeat(np.arange(self.n_clusters), np.diff(self.ptr))
            table[cluster, self.vertex] = np.arange(len(self.vertex), dtype=np.int32)
            self._node_map = table
        return self._node_map

    def membership_keys(self, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-centre lookup keys for :meth:`contains_keyed`: three (k,) int64 arrays."""
        bit = self.bit_of[centres]
        return self.cluster_of[centres] * self.n_vertices, bit // WORD_BITS, bit % WORD_BITS

    def contains_keyed(self, row: np.ndarray, col: np.ndarray, shift: np.ndarray, vertices: np.ndarray) -> np.ndarray:
        """:meth:`contains_pairs` with the centres' keys from :meth:`membership_keys`."""
        node = np.take(self.node_map().ravel(), row + vertices)
        word = np.take(self.words.ravel(), np.maximum(node, 0) * self.n_words + col)
        return (node >= 0) & ((word >> shift.astype(np.uint64)) & np.uint64(1)).astype(bool)

    def contains_pairs(self, centres: np.ndarray, vertices: np.ndarray) -> np.ndarray:
        """Whether ``vertices[i]`` lies in the ball of ``centres[i]``; (k,) bool."""
        return self.contains_keyed(*self.membership_keys(centres), vertices)


def make_clusters(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Group vertices into clusters of centres that are close in space.

    vertices : (n, 3) float. Returns cluster_of (n,), bit_of (n,) and sources
    (c, 64 * w) int64 with -1 padding; see :class:`BallSets`.
    """
    n = len(vertices)
    n_words = -(-n // WORD_BITS) if n <= SINGLE_CLUSTER_MAX else CLUSTER_WORDS
    size = n_words * WORD_BITS
    order = morton_order(vertices)
    n_clusters = -(-n // size)
    sources = np.full(n_clusters * size, -1, dtype=np.int64)
    sources[:n] = order
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    return rank // size, rank % size, sources.reshape(n_clusters, size)


def _cluster_levels(graph: MeshGraph, cluster_of: np.ndarray, n_clusters: int,
                    max_hops: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hop distance from every cluster to every vertex within ``max_hops`` of it.

    Breadth-first search from all clusters at once, one bit per cluster per vertex.
    Returns (vertex, cluster, level) int64 triples sorted by level.
    """
    n = graph.n_vertices
    n_words = -(-n_clusters // WORD_BITS)
    reach = np.zeros((n + 1, n_words), dtype=np.uint64)
    reach[np.arange(n), cluster_of // WORD_BITS] = np.uint64(1) << (cluster_of % WORD_BITS).astype(np.uint64)
    found = [(np.arange(n), cluster_of, np.zeros(n, dtype=np.int64))]
    neighbour_or = _NeighbourOr(graph.neighbours[:n].T, n)
    for level in range(1, max_hops + 1):
        grown = neighbour_or(reach, n)
        added = grown & ~reach[:n]
        vertex, cluster = set_bits(added)
        if len(vertex) == 0:
            break
        found.append((vertex, cluster, np.full(len(vertex), level, dtype=np.int64)))
        reach[:n] = grown
    return tuple(np.concatenate(part) for part in zip(*found))


DENSE_COLUMNS = 7  # self + 6 neighbours: most vertices of a near-equilateral mesh have degree <= 6


class _NeighbourOr:
    """OR of the words of each node and its neighbours, for a prefix of the nodes.

    table : (d + 1, k) int, node indices, ``sentinel`` where a node has fewer neighbours.
    Columns past DENSE_COLUMNS are kept as the sorted list of nodes that use them.
    """

    def __init__(self, table: np.ndarray, sentinel: int):
        self.dense = np.ascontiguousarray(table[:DENSE_COLUMNS])
        self.sparse = []
        for column in table[DENSE_COLUMNS:]:
            rows = np.nonzero(column != sentinel)[0]
            self.sparse.append((rows, column[rows]))

    def __call__(self, words: np.ndarray, m: int) -> np.ndarray:
        grown = np.take(words, self.dense[0, :m], axis=0)
        for column in self.dense[1:]:
            grown |= np.take(words, column[:m], axis=0)
        for rows, nodes in self.sparse:
            used = int(np.searchsorted(rows, m))
            if used:
                grown[rows[:used]] |= np.take(words, nodes[:used], axis=0)
        return grown


def _grow_numpy(words: np.ndarray, neighbour_or: _NeighbourOr, within: np.ndarray, max_hops: int) -> None:
    """Breadth-first growth of packed balls, in place: step ``h`` sets each of the first
    ``within[h]`` nodes' words to the OR of its own and its neighbours' words after step
    ``h - 1``.

    words : (count + 1, w) uint64, the last row zero (the sentinel's) ; within :
    (max_hops + 1,) int, nondecreasing, at most count. Stops once a step over all nodes
    changes nothing.
    """
    count = len(words) - 1
    for hops in range(1, max_hops + 1):
        m = int(within[hops])
        grown = neighbour_or(words, m)
        if m == count and np.array_equal(grown, words[:m]):
            break
        words[:m] = grown


@numba.njit(cache=True, nogil=True)
def _grow_kernel(words, table, within, max_hops):  # pragma: no cover - compiled
    """:func:`_grow_numpy` in a compiled loop: the same steps, the same bits.

    words : (count + 1, w) uint64, grown in place ; table : (d + 1, count) int64, node i's
    own row, then its neighbours' rows (``count``, the zero row, where it has fewer) ;
    within : (max_hops + 1,) int64.
    """
    count, n_words = words.shape[0] - 1, words.shape[1]
    width = table.shape[0]
    grown = np.empty_like(words)
    for hops in range(1, max_hops + 1):
        m = within[hops]
        changed = False
        for i in range(m):
            out, own = grown[i], words[table[0, i]]
            for k in range(n_words):
                out[k] = own[k]
            for j in range(1, width):
                row = table[j, i]
                if row == count:
                    continue
                other = words[row]
                for k in range(n_words):  # contiguous: the compiler vectorises it
                    out[k] |= other[k]
            if not changed:
                mine = words[i]
                for k in range(n_words):
                    if out[k] != mine[k]:
                        changed = True
                        break
        if m == count and not changed:
            break
        words[:m] = grown[:m]


def _groups(n_clusters: int, n_vertices: int) -> list[tuple[int, int]]:
    """Cluster ranges whose (clusters x vertices) int32 maps fit in MAP_BYTES."""
    per_group = max(1, MAP_BYTES // (4 * (n_vertices + 1)))
    return [(start, min(start + per_group, n_clusters)) for start in range(0, n_clusters, per_group)]


def hop_balls(graph: MeshGraph, vertices: np.ndarray, max_hops: int, compiled: bool = True) -> BallSets:
    """Balls of all vertices with at most ``max_hops`` edges on the shortest edge path.

    Parameters
    ----------
    graph : MeshGraph
    vertices : (n, 3) float, positions (used only to form spatially compact clusters).
    max_hops : int >= 0
    compiled : bool
        Grow the words in a compiled loop (:func:`_grow_kernel`) or with numpy
        (:func:`_grow_numpy`, the reference); the same bits either way.
    """
    cluster_of, bit_of, sources = make_clusters(vertices)
    n_clusters, n_words = len(sources), sources.shape[1] // WORD_BITS
    n = graph.n_vertices
    node_vertex, node_cluster, node_level = _cluster_levels(graph, cluster_of, n_clusters, max_hops)
    parts = []
    for start, stop in _groups(n_clusters, n):
        pick = np.nonzero((node_cluster >= start) & (node_cluster < stop))[0]
        vertex, cluster, level = node_vertex[pick], node_cluster[pick] - start, node_level[pick]
        count = len(vertex)
        local = np.full((stop - start, n + 1), -1, dtype=np.int32)
        local[cluster, vertex] = np.arange(count, dtype=np.int32)
        table = local[cluster[None, :], graph.neighbours[vertex].T]  # (d + 1, count)
        table[table < 0] = count  # the zero word
        words = np.zeros((count + 1, n_words), dtype=np.uint64)
        centre = np.nonzero(level == 0)[0]
        bit = bit_of[vertex[centre]]
        words[centre, bit // WORD_BITS] = np.uint64(1) << (bit % WORD_BITS).astype(np.uint64)
        # Only vertices within `hops` of their cluster can be in a ball after `hops` steps;
        # nodes are sorted by level, so they are a prefix.
        within = np.searchsorted(level, np.arange(max_hops + 1), side="right")
        if compiled:
            _grow_kernel(words, np.ascontiguousarray(table, dtype=np.int64), within.astype(np.int64), max_hops)
        else:
            _grow_numpy(words, _NeighbourOr(table, count), within, max_hops)
        parts.append((cluster + start, vertex, words[:count]))
    cluster = np.concatenate([p[0] for p in parts])
    vertex = np.concatenate([p[1] for p in parts])
    words = np.concatenate([p[2] for p in parts])
    order = np.lexsort((vertex, cluster))
    ptr = np.concatenate([[0], np.cumsum(np.bincount(cluster, minlength=n_clusters))])
    return BallSets(cluster_of, bit_of, sources, ptr, vertex[order], words[order])


def distance_balls(vertices: np.ndarray, distances: Callable[[np.ndarray], np.ndarray],
                   radius: float) -> BallSets:
    """Balls from any distance: vertices q with ``distances(P)[i, q] <= radius``.

    Parameters
    ----------
    vertices : (n, 3) float, positions (to form clusters).
    distances : callable, (k,) int64 centres -> (k, n) float64 distances (inf = unreachable).
    radius : float > 0
    """
    cluster_of, bit_of, sources = make_clusters(vertices)
    n_words = sources.shape[1] // WORD_BITS
    limit = radius * (1 + DIST_RTOL)
    ptr, vertex, words = [0], [], []
    for row in sources:
        centres = row[row >= 0]
        inside = np.zeros((len(row), len(vertices)), dtype=bool)
        inside[: len(centres)] = distances(centres) <= limit
        inside[np.arange(len(centres)), centres] = True
        region = np.nonzero(inside.any(axis=0))[0]
        vertex.append(region)
        words.append(words_of(inside[:, region].T, n_words))
        ptr.append(ptr[-1] + len(region))
    return BallSets(cluster_of, bit_of, sources, np.asarray(ptr, dtype=np.int64),
                    np.concatenate(vertex), np.concatenate(words))


def edge_distances(graph: MeshGraph, radius: float) -> Callable[[np.ndarray], np.ndarray]:
    """Shortest edge-path lengths from given centres, searched up to ``radius``."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    n = graph.n_vertices
    # csgraph drops zero weights; a zero-length edge still joins its vertices.
    weight = np.maximum(graph.edge_lengths, np.finfo(float).tiny)
    matrix = sp.csr_matrix((weight, (graph.edges[:, 0], graph.edges[:, 1])), shape=(n, n))
    limit = radius * (1 + DIST_RTOL)

    def distances(centres: np.ndarray) -> np.ndarray:
        return dijkstra(matrix, directed=False, indices=centres, limit=limit)

    return distances


def heat_distances(vertices: np.ndarray, faces: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """Heat-method geodesic distances (potpourri3d) from given centres.

    One MeshHeatMethodDistanceSolver per connected component of faces; distances to
    other components are inf, and so are non-finite solver outputs.
    """
    import potpourri3d as pp3d

    n = len(vertices)
    _, label = face_components(faces, n)
    solvers, local_index, members = {}, np.full(n, -1, dtype=np.int64), {}
    for component in np.unique(label[faces[:, 0]]):
        keep = faces[label[faces[:, 0]] == component]
        used = np.unique(keep)
        local_index[used] = np.arange(len(used))
        members[component] = used
        solvers[component] = pp3d.MeshHeatMethodDistanceSolver(vertices[used], local_index[keep])

    def distances(centres: np.ndarray) -> np.ndarray:
        out = np.full((len(centres), n), np.inf)
        for i, centre in enumerate(centres):
            component = label[centre]
            if component in solvers:
                values = solvers[component].compute_distance(int(local_index[centre]))
                out[i, members[component]] = np.where(np.isfinite(values), values, np.inf)
            out[i, centre] = 0.0
        return out

    return distances


# ----------------------------------------------------------------------------- ball moments

_BYTE_BITS = np.unpackbits(np.arange(256, dtype=np.uint8)[:, None], axis=1, bitorder="little").astype(np.float64)
# Region rows per membership product: small enough for the (rows x centres) float block to
# stay in cache and for OpenBLAS to stay single-threaded (it threads above m * n * k =
# 2**18, and threads thrash when the pipeline's other processes hold the cores).
_GEMM_SIZE = 2**18


def ball_moments(balls: BallSets, vertices: np.ndarray, curvature: np.ndarray, labels: np.ndarray | None = None):
    """Size, S_r, centre of mass and covariance of every ball.

    Returns sizes (n,) int64, sphere_score (n,), centres (n, 3), covariances (n, 3, 3).
    Per cluster, (features x region) @ (region x centres) membership products, the 0/1
    membership expanded from the packed words by a byte lookup, a cache-sized block of
    rows at a time. ``labels`` : (n,) int, the vertices' face components (optional): a
    cluster whose every ball is its centre's whole component (:func:`whole_cluster_columns`;
    every ball at a large radius) then multiplies by one column per component instead of
    one per centre, in the same row blocks, a whole word of columns as the full product's
    (tests/test_scores.py and tests/test_mesh_stages.py compare the bits with ``labels=None``).
    """
    n = len(vertices)
    width = balls.n_words * WORD_BITS
    rows = max(8, _GEMM_SIZE // (11 * width))  # the same row blocks whatever the columns
    sums = np.zeros((n, 11))
    component_sizes = None if labels is None else np.bincount(labels)
    for cluster in range(balls.n_clusters):
        part = balls.region(cluster)
        region = balls.vertex[part]
        centres = balls.sources[cluster]
        valid = centres >= 0
        shift = vertices[region].mean(axis=0)
        y = vertices[region] - shift
        features = np.column_stack([np.ones(len(region)), curvature[region], y,
                                    y[:, 0] * y[:, 0], y[:, 0] * y[:, 1], y[:, 0] * y[:, 2],
                                    y[:, 1] * y[:, 1], y[:, 1] * y[:, 2], y[:, 2] * y[:, 2]])
        whole = None if labels is None else whole_cluster_columns(balls, cluster, labels, component_sizes)
        if whole is None:
            packed = balls.words[part].view(np.uint8).reshape(len(region), -1)
            columns, pick = width, valid

            def member(row):
                return np.take(_BYTE_BITS, packed[row:row + rows], axis=0).reshape(-1, width)
        else:
            region_column, pick = whole
            columns = -(-(int(pick.max()) + 1) // WORD_BITS) * WORD_BITS
            indicator = np.zeros((len(region), columns))
            indicator[np.arange(len(region)), region_column] = 1.0

            def member(row):
                return indicator[row:row + rows]
        block = np.zeros((11, columns))
        for row in range(0, len(region), rows):
            block += features[row:row + rows].T @ member(row)
        block = block[:, pick].T
        count = block[:, :1]
        mean = block[:, 2:5] / count
        sums[centres[valid], 0:2] = block[:, 0:2]
        sums[centres[valid], 2:5] = mean + shift
        sums[centres[valid], 5:] = block[:, 5:] / count - _outer6(mean)
    sizes = np.rint(sums[:, 0]).astype(np.int64)
    centres = sums[:, 2:5].copy()
    xx, xy, xz, yy, yz, zz = sums[:, 5:].T
    covariances = np.stack([np.stack([xx, xy, xz], -1), np.stack([xy, yy, yz], -1),
                            np.stack([xz, yz, zz], -1)], axis=1)
    return sizes, sums[:, 1].copy(), centres, covariances


def whole_cluster_columns(balls: BallSets, cluster: int, labels: np.ndarray, component_sizes: np.ndarray):
    """Whether every ball of a cluster is its centre's whole face component; if so, the
    columns of :func:`ball_moments`' product with one column per component.

    labels : (n,) int, face components (``face_components``) ; component_sizes :
    ``np.bincount(labels)``, counted once for all clusters. Returns None, or (region column
    (t,) int64, each region vertex's component among the cluster's, in region order ; centre
    column (c,) int64, each valid centre's). Every ball is whole when the region holds
    every vertex of the centres' components and no other, and each region vertex's word has
    exactly the bits of the centres of its own component.
    """
    part = balls.region(cluster)
    region = balls.vertex[part]
    centres = balls.sources[cluster]
    bits = np.nonzero(centres >= 0)[0]
    components, centre_column = np.unique(labels[centres[bits]], return_inverse=True)
    if len(region) != component_sizes[components].sum():
        return None
    region_column = np.minimum(np.searchsorted(components, labels[region]), len(components) - 1)
    if not np.array_equal(components[region_column], labels[region]):
        return None
    masks = np.zeros((len(components), balls.n_words), dtype=np.uint64)
    np.bitwise_or.at(masks, (centre_column, bits // WORD_BITS), np.uint64(1) << (bits % WORD_BITS).astype(np.uint64))
    if not np.array_equal(balls.words[part], masks[region_column]):
        return None
    return region_column.astype(np.int64), centre_column.astype(np.int64)


def _outer6(mean: np.ndarray) -> np.ndarray:
    x, y, z = mean.T
    return np.stack([x * x, x * y, x * z, y * y, y * z, z * z], axis=1)


def principal_axes(covariances: np.ndarray, labels: np.ndarray | None = None) -> np.ndarray:
    """Unit eigenvector of the largest eigenvalue, largest-magnitude coordinate positive; (n, 3).

    labels : (n,) int, optional: a covariance bit for bit that of the first row with the
    same label (every ball whole: one matrix per component) takes that row's axis, decomposed
    once; the same vectors as a decomposition per row (LAPACK solves each matrix alone).
    """
    rows = np.arange(len(covariances))
    if labels is not None and len(rows):
        _, first = np.unique(labels, return_index=True)
        lead = np.zeros(int(labels.max()) + 1, dtype=np.int64)
        lead[labels[first]] = first
        lead = lead[labels]
        same = (covariances == covariances[lead]).reshape(len(rows), -1).all(axis=1)
        rows = np.where(same, lead, rows)
    solve = np.unique(rows)
    _, vectors = np.linalg.eigh(covariances[solve])
    axes = np.empty((len(rows), 3))
    axes[solve] = vectors[:, :, 2]
    axes = axes[rows]
    pivot = np.argmax(np.abs(axes), axis=1)
    sign = np.sign(axes[np.arange(len(axes)), pivot])
    return axes * np.where(sign == 0, 1.0, sign)[:, None]
