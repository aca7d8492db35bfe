"""Which ball to grasp: the paper's ranking, and ``holdable``, which prefers places a hand can hold.

Pure functions and small classes on arrays; object units, radians. Used by
:class:`geocage.scores.scoring.ScoreResult`.

``paper`` (the paper, Sec. IV-C, as this project always ran it)
    S^2: vertices by S_r descending among non-concave centres; S^1: all vertices by W_r
    descending; ties (scores equal after rounding to multiples of TIE_TOL) to the lower
    vertex index. On a mesh where many balls tie (at scale 1 every ball of a genus-0
    object has S = 4 pi, and most have W = 2 pi) the choice is therefore the file's
    first vertex.

``holdable``
    S^1, which closed rings count.  A closed piece of Pi ∩ G_r(p) counts as W = 2 pi only
    if it winds around Z (its swept angle is at least 2 pi - WIND_TOL) or it is a genuine
    handle: *non-separating* (cutting the surface along it leaves its component
    connected) and at least ``min_ring_edges`` mean edge lengths round (the length of
    its crossing-point polygon). Any other closed piece gets its swept angle (0 for a
    loop that does not go round Z: the tiny loops that noise grows around spurious
    handles). Open paths keep the winding method's value.
    Whether a ring separates is decided for all rings at once by Z/2 homology
    (:class:`CutParity`): a closed curve made of plane crossings is separating exactly
    when it crosses every cycle of a homology basis of its (capped) surface an even
    number of times; the basis comes from a tree-cotree decomposition.

    S^1 ties: the larger *slip margin* first, then the lower index. Cut the surface along
    the ring; for each of the two sides, project its vertices along a slide direction d
    onto Pi and take the largest distance by which a projected vertex lies outside the
    ring's polygon: how far the ring would have to grow (in its plane) to let that side
    slide through it along d. The margin is the smallest over the two sides (the easier
    way out) and over the directions d tried: A itself and, with ``slip_cone`` > 0, the
    directions tilted from A by every SLIP_TILT_STEP degrees up to ``slip_cone``, at
    SLIP_AZIMUTHS azimuths round A (an oblique ring round a leg's root slides off along
    the leg, not along its own axis). ``slip_cone`` = 0 slides along A only, as this
    project ranked before. A non-separating ring (a handle)
    cannot be slid off: infinite margin. An open path has no sides: margin 0. Then the
    centre nearer to its ball's plane (smaller |(x_p - Z) . A|: p on its own ring; balls
    that cover a whole object share one ring), then the index. Margins
    are computed lazily, for the candidates that can still win, in the order of an
    upper bound (the farthest projected vertex of the component minus the ring's
    distance from Z, valid for rings around Z), stopping as soon as no remaining
    candidate's bound can beat the ones found; rings that are the same piece of the
    same plane are computed once. Over the slanted slides a margin is found best-first: a
    slide is skipped once a lower bound of its value (its farthest projected point beyond
    the polygon's reach, or what a nearby slide found minus the side's largest height times
    the distance between the two slants: the distance outside a polygon is 1-Lipschitz)
    reaches the smallest value found; and a ring that drops below the value it must beat
    to enter the first n stops there (its exact margin is not needed).

    S^2: besides concave centres, centres whose ball bends *towards* the hand are
    excluded, ``(Z_r(p) - x_p) . n_p > 0`` (the ball's centre of mass lies on the
    outer side of p, as on the floor inside a cup: a hand over p meets the rest of the
    ball before it can close). Ties: the larger S at half the radius first, then the
    lower index, so that on a shape where every ball scores 4 pi the choice depends on
    the shape, not on the vertex order.

Every tie-break ends with the vertex index, so rankings are total; on a mesh without
exact symmetries the holdable choices do not depend on vertex order (tested by
permuting vertices).
"""

from __future__ import annotations

from functools import cached_property
from typing import Callable

import numba
import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components, minimum_spanning_tree

from geocage.scores.curvature import edge_face_counts
from geocage.scores.slip import distance_from_origin, farthest, ring_margin, ring_sides, slide_slants
from geocage.scores.winding import unique_crossings

RANKINGS = ("holdable", "paper")
TIE_TOL = 1e-9    # scores this close are tied (then ordered by the next key)
WIND_TOL = 1e-6   # a closed loop winds around Z when its swept angle is >= 2 pi - WIND_TOL
TWO_PI = 2.0 * np.pi
BLOCK_VALUES = 1 << 21  # ring records are made for this many (ring, vertex) pairs at a time


# ----------------------------------------------------------------------------- lazy ranking

def rank(score: np.ndarray, eligible: np.ndarray, n: int | None = None,
         tiebreak: Callable[[np.ndarray], np.ndarray] | None = None,
         bound: Callable[[np.ndarray], np.ndarray] | None = None,
         second: np.ndarray | None = None) -> np.ndarray:
    """The first n eligible vertices by score descending, ties by ``tiebreak`` descending,
    then by ``second`` descending, then by index.

    score : (k,) float ; eligible : (k,) bool ; n : int or None (all).
    tiebreak : callable, (j,) vertex indices -> (j,) float, only ever called on vertices
        that tie on ``score`` and may enter the first n.
    bound : callable, (j,) indices -> (j,) float upper bounds of ``tiebreak``; with it,
        tie-breaks are computed lazily, in bound order, until no bound can change the
        result, and ``tiebreak`` is called as ``tiebreak(indices, floor)``: for a vertex
        whose value lies below ``floor`` (the value a vertex must beat to enter the first
        n, -inf until n are known) it may return any value below ``floor`` instead of the
        exact one.
    second : (k,) float, optional, the last key before the index.
    Returns (min(n, eligible count),) int64.
    """
    index = np.nonzero(eligible)[0]
    key = _tie_key(score[index])
    order = index[np.lexsort((index, -key))]
    if tiebreak is None:
        return order if n is None else order[:n]
    key = _tie_key(score[order])
    wanted = len(order) if n is None else min(int(n), len(order))
    out, start = [], 0
    while start < len(order) and sum(len(part) for part in out) < wanted:
        stop = int(np.searchsorted(-key, -key[start], side="right"))
        tier = order[start:stop]
        need = wanted - sum(len(part) for part in out)
        if len(tier) > 1:
            tier = _order_tier(tier, need, tiebreak, bound, second)
        out.append(tier[:need])
        start = stop
    return np.concatenate(out).astype(np.int64) if out else np.zeros(0, dtype=np.int64)


def _order_tier(tier: np.ndarray, need: int, tiebreak, bound, second=None) -> np.ndarray:
    """The first ``need`` of a tie tier (sorted by index) by tiebreak, then second (both
    descending), then index."""
    last = np.zeros(len(tier)) if second is None else -_tie_key(second[tier])
    if bound is None or need >= len(tier):
        values = tiebreak(tier)
        return tier[np.lexsort((tier, last, -_tie_key(values)))]
    upper = np.asarray(bound(tier), dtype=np.float64)
    by_bound = np.lexsort((tier, -upper))
    done = np.zeros(len(tier), dtype=bool)
    values = np.full(len(tier), -np.inf)
    # candidates in bound order, those with equal bounds (as the same ring has) together
    ordered = upper[by_bound]
    breaks = np.concatenate([[0], np.nonzero(ordered[1:] != ordered[:-1])[0] + 1, [len(tier)]])
    for start, stop in zip(breaks[:-1], breaks[1:]):
        pick = by_bound[start:stop]
        floor = -np.inf
        if done.sum() >= need:  # a value must beat the need-th best found; ties (TIE_TOL) need the exact value
            floor = -np.partition(-values[done], need - 1)[need - 1] - 2.0 * TIE_TOL
        values[pick] = tiebreak(tier[pick], floor)
        done[pick] = True
        if need <= stop < len(tier):
            # stop once the need-th best found beats every bound not yet evaluated
            found = np.partition(-values[done], need - 1)[need - 1]
            if -found > upper[by_bound[stop]] + TIE_TOL:
                break
    evaluated = np.nonzero(done)[0]
    best = evaluated[np.lexsort((tier[evaluated], last[evaluated], -_tie_key(values[evaluated])))]
    return tier[best]


def _tie_key(values: np.ndarray) -> np.ndarray:
    """Values rounded to multiples of TIE_TOL (infinities kept), for sorting."""
    values = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(values)
    out = values.copy()
    out[finite] = np.rint(values[finite] / TIE_TOL)
    return out


# ----------------------------------------------------------------------------- topology

def undirected_keys(u: np.ndarray, w: np.ndarray, n: int) -> np.ndarray:
    """Key min(u, w) * n + max(u, w) of the undirected edges (u, w) of a mesh of n vertices;
    u, w (k,) int64 -> (k,) int64. For sorted unique edges (u < w) it is u * n + w, the
    ``edge_keys`` of :class:`CutParity` and :class:`SlipMargins`."""
    return np.minimum(u, w) * n + np.maximum(u, w)


class CutParity:
    """Z/2 homology of a triangle mesh, to tell separating closed curves from handles.

    The mesh's boundary loops are capped (a cone vertex per loop: capping changes no
    curve's separation); if the result is a closed 2-manifold, a tree-cotree
    decomposition gives 2g edges, each closing a cycle of a homology basis with its tree
    path. A closed curve of plane crossings is separating exactly when it crosses each
    basis cycle an even number of times (it already crosses every triangle's boundary an
    even number of times). ``valid`` is False where the capped mesh is not a closed
    manifold; callers then test connectivity directly.

    vertices count n, faces (m, 3) int64, edges (e, 2) int64 sorted unique (u < w);
    labels (n,) the mesh's connected components through faces, and counts (e,) the faces
    on each edge, if already known.
    """

    def __init__(self, n: int, faces: np.ndarray, edges: np.ndarray, labels: np.ndarray | None = None,
                 counts: np.ndarray | None = None):
        self.n = n
        self.edges = edges
        self.edge_keys = edges[:, 0] * n + edges[:, 1]
        if counts is not None and len(counts) != len(edges):
            raise ValueError(f"counts must have one entry per edge ({len(edges)}), got {len(counts)}")
        self._faces, self._all_edges, self.n_total, self.valid = _capped(n, faces, edges, counts)
        self._used = np.zeros(self.n_total, dtype=bool)  # vertices in a face of the capped mesh
        self._used[self._faces.ravel()] = True
        self._labels = None
        if labels is not None:  # a cone joins only its own loop's vertices: it takes their label
            spokes = self._all_edges[len(edges):]
            self._labels = np.empty(self.n_total, dtype=np.int64)
            self._labels[:n] = labels
            self._labels[spokes[:, 1]] = labels[spokes[:, 0]]
        self.generators = 0
        if self.valid:  # E - V - F + 2c = 2g of the capped closed surface (vertices in faces only)
            # capping adds no component: the mesh's own face components (``labels``, (n,), if known) count
            n_comp = (len(np.unique(labels[self._used[:n]])) if labels is not None
                      else self._components[0])
            self.generators = int(len(self._all_edges) - int(self._used.sum()) - len(self._faces) + 2 * n_comp)

    @cached_property
    def _components(self):
        """Components of the capped mesh's faces: count (vertices in no face left out) and (n_total,) labels."""
        if self._labels is not None:
            return len(np.unique(self._labels[self._used])), self._labels
        n_comp, label = connected_components(self._adjacency, directed=False)
        return n_comp - int((~self._used).sum()), label

    @cached_property
    def _adjacency(self) -> csr_matrix:
        e = self._all_edges
        return csr_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])),
                          shape=(self.n_total, self.n_total))

    @cached_property
    def _tree(self):
        """Breadth-first spanning forest: parent (n_total,), tree child of each mesh edge
        (-1 off the tree), of every capped edge, and the non-root vertices in breadth-first
        order (parents before children)."""
        # one tree per component, rooted at its lowest vertex; vertices in no face stay roots
        _, roots = np.unique(self._components[1], return_index=True)
        e = np.ascontiguousarray(self._all_edges, dtype=np.int64)
        parent, visits = _bfs_forest(self.n_total, e, roots.astype(np.int64))
        child = np.where(parent[e[:, 1]] == e[:, 0], e[:, 1], np.where(parent[e[:, 0]] == e[:, 1], e[:, 0], -1))
        return parent, child, visits

    @cached_property
    def _homology(self):
        """Tree-cotree: the 2g leftover edges' slots per mesh edge (-1 elsewhere) and, per
        generator, which tree edges (by child vertex) its cycle uses: (2g, n_total) bool."""
        return self.homology(compiled=True)

    def homology(self, compiled: bool = True):
        """What :attr:`_homology` holds, computed afresh: with compiled loops for the dual
        spanning forest (Kruskal in weight order, which is the minimum spanning forest that
        scipy finds: the weights are distinct) and the generators' tree paths, or
        (``compiled=False``) with scipy and numpy, the reference; the same arrays."""
        parent, child, _ = self._tree
        faces, e, n_total = self._faces, self._all_edges, self.n_total
        keys = np.sort(e, axis=1)
        keys = keys[:, 0] * n_total + keys[:, 1]
        # the face pair of every edge of the capped mesh (each edge is in exactly two faces)
        corner = np.sort(np.stack([faces, np.roll(faces, -1, axis=1)], axis=2), axis=2).reshape(-1, 2)
        corner_keys = corner[:, 0] * n_total + corner[:, 1]
        order = np.argsort(corner_keys, kind="stable")
        by_key = np.argsort(keys, kind="stable")
        edge_of_pair = by_key[np.searchsorted(keys[by_key], corner_keys[order][::2])]
        face_pair = np.empty((len(keys), 2), dtype=np.int64)
        face_pair[edge_of_pair] = (order // 3).reshape(-1, 2)
        # dual spanning forest over the edges not in the tree (parallel dual edges: the first)
        rest = np.nonzero(child < 0)[0]
        m_total = len(faces)
        low, high = face_pair[rest].min(axis=1), face_pair[rest].max(axis=1)
        _, first = np.unique(low * m_total + high, return_index=True)
        rest_simple = rest[np.sort(first)]
        cotree = np.zeros(len(e), dtype=bool)
        if compiled:
            cotree[rest_simple[_kruskal(face_pair[rest_simple, 0], face_pair[rest_simple, 1], m_total)]] = True
        else:
            dual = coo_matrix((np.arange(1, len(rest_simple) + 1, dtype=np.float64),
                               (face_pair[rest_simple].min(axis=1), face_pair[rest_simple].max(axis=1))),
                              shape=(m_total, m_total)).tocsr()
            forest = minimum_spanning_tree(dual).tocoo()
            cotree[rest_simple[np.rint(forest.data).astype(np.int64) - 1]] = True
        leftover = np.nonzero((child < 0) & ~cotree)[0]
        # generator l: the edge itself plus the tree path between its ends; a crossing of
        # tree edge (parent(c), c) lies on that path when c is an ancestor-or-self of
        # exactly one of the two ends
        if compiled:
            marks = _generator_marks(np.ascontiguousarray(e[leftover]), parent, n_total)
        else:
            marks = np.zeros((len(leftover), n_total), dtype=bool)
            for end in (0, 1):
                current = e[leftover, end].copy()
                rows = np.arange(len(leftover))
                while len(current):
                    marks[rows, current] ^= True
                    current = parent[current]
                    keep = current >= 0
                    current, rows = current[keep], rows[keep]
        slot = np.full(len(e), -1, dtype=np.int64)
        slot[leftover] = np.arange(len(leftover))
        return slot[: len(self.edges)], marks  # the mesh's own edges come first

    def edge_ids(self, u: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Rows of ``edges`` of the undirected edges (u, w); (k,) int64."""
        return np.searchsorted(self.edge_keys, undirected_keys(u, w, self.n))

    def non_separating(self, ptr: np.ndarray, edge_u: np.ndarray, edge_w: np.ndarray,
                       use: np.ndarray, compiled: bool = True) -> np.ndarray:
        """For closed curves given as their crossed edges, curve i's in rows ptr[i]:ptr[i + 1]
        of edge_u, edge_w (t,), rows with ``use`` False ignored: (n_curves,) bool, True
        where the curve does not separate its surface. Requires ``valid``. The parities
        are counted in a compiled loop, or (``compiled=False``) with numpy, the reference."""
        n_curves = len(ptr) - 1
        if not self.generators or not len(edge_u):
            return np.zeros(n_curves, dtype=bool)
        leftover_slot, marks = self._homology
        if compiled:  # the used rows only, in their order: the same parities
            rows = np.nonzero(use)[0]
            edge = self.edge_ids(edge_u[rows], edge_w[rows])
            kept = np.concatenate([[0], np.cumsum(use, dtype=np.int64)])[np.asarray(ptr)]
            return _odd_crossings(kept, self._tree[1][edge], leftover_slot[edge], np.ones(len(rows), dtype=np.bool_),
                                  np.ascontiguousarray(marks.T))
        edge = self.edge_ids(edge_u, edge_w)
        child = self._tree[1][edge]
        slot = leftover_slot[edge]
        crossing = np.zeros((len(edge), self.generators), dtype=np.int8)
        tree = use & (child >= 0)
        crossing[tree] = marks[:, child[tree]].T
        own = np.nonzero(use & (slot >= 0))[0]
        crossing[own, slot[own]] ^= 1
        has = np.diff(ptr) > 0
        parity = np.zeros((n_curves, self.generators), dtype=np.int64)
        if has.any():
            parity[has] = np.add.reduceat(crossing.astype(np.int64), ptr[:-1][has], axis=0)
        return (parity % 2).any(axis=1)

    def sides(self, owner: np.ndarray, edge_u: np.ndarray, edge_w: np.ndarray, n_owners: int) -> np.ndarray:
        """Side of every vertex of each separating closed curve's cut: (n_owners, n) bool,
        the parity of the curve's crossings along the tree path from the root (meaningful
        within the curve's component, for curves that separate it). Requires ``valid``."""
        parent, _, top_down = self._tree
        ptr, children = self.crossed_tree_edges(owner, edge_u, edge_w, n_owners)
        flips = np.zeros((n_owners, self.n_total), dtype=bool)
        flips[np.repeat(np.arange(n_owners), np.diff(ptr)), children] = True
        return _propagate(top_down, parent, flips)[:, : self.n]

    def crossed_tree_edges(self, owner: np.ndarray, edge_u: np.ndarray, edge_w: np.ndarray,
                           n_owners: int) -> tuple[np.ndarray, np.ndarray]:
        """The tree edges each curve crosses, by their child vertex: curve i's are
        children[ptr[i]:ptr[i + 1]] (a curve crosses an edge at most once); (n_owners + 1,)
        and (c,) int64. Crossings given as owner (t,) (sorted) and the crossed edges."""
        child = self._tree[1][self.edge_ids(edge_u, edge_w)]
        tree = child >= 0
        ptr = np.concatenate([[0], np.cumsum(np.bincount(owner[tree], minlength=n_owners))]).astype(np.int64)
        return ptr, np.ascontiguousarray(child[tree], dtype=np.int64)

    @property
    def tree_order(self) -> tuple[np.ndarray, np.ndarray]:
        """The spanning forest's parent (n_total,) and its non-root vertices, parents first."""
        parent, _, top_down = self._tree
        return parent, top_down


@numba.njit(cache=True, nogil=True)
def _bfs_forest(n, edges, roots):  # pragma: no cover - compiled
    """Breadth-first spanning forest of the undirected graph on n vertices with edges (e, 2),
    one tree from each root (int64 (r,)), neighbours in ascending order (the order of
    scipy's breadth_first_order): parent (n,) (-1 at roots and unreached vertices) and the
    reached non-root vertices in visiting order (parents before children)."""
    start = np.zeros(n + 1, dtype=np.int64)
    for i in range(edges.shape[0]):
        start[edges[i, 0] + 1] += 1
        start[edges[i, 1] + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    neighbours = np.empty(start[n], dtype=np.int64)
    for i in range(edges.shape[0]):
        u, w = edges[i, 0], edges[i, 1]
        neighbours[fill[u]] = w
        fill[u] += 1
        neighbours[fill[w]] = u
        fill[w] += 1
    for v in range(n):
        neighbours[start[v]:start[v + 1]].sort()
    parent = np.full(n, -1, dtype=np.int64)
    seen = np.zeros(n, dtype=np.bool_)
    queue = np.empty(n, dtype=np.int64)
    tail = 0
    for root in roots:
        if seen[root] or start[root] == start[root + 1]:
            continue
        seen[root] = True
        head = tail
        queue[tail] = root
        tail += 1
        while head < tail:
            v = queue[head]
            head += 1
            for j in range(start[v], start[v + 1]):
                w = neighbours[j]
                if not seen[w]:
                    seen[w] = True
                    parent[w] = v
                    queue[tail] = w
                    tail += 1
    order = np.empty(n, dtype=np.int64)
    k = 0
    for j in range(tail):
        if parent[queue[j]] >= 0:
            order[k] = queue[j]
            k += 1
    return parent, order[:k]


@numba.njit(cache=True, nogil=True)
def _odd_crossings(ptr, child, slot, use, marks_by_vertex):  # pragma: no cover - compiled
    """Whether curve i crosses some generator an odd number of times: its used rows
    ptr[i]:ptr[i + 1] each cross the generators marked at their tree child (``child`` >= 0,
    ``marks_by_vertex`` (n_total, 2g) bool) or their own leftover slot (``slot`` >= 0);
    (n_curves,) bool."""
    n_curves, g = len(ptr) - 1, marks_by_vertex.shape[1]
    out = np.zeros(n_curves, dtype=np.bool_)
    parity = np.zeros(g, dtype=np.bool_)
    for i in range(n_curves):
        parity[:] = False
        for r in range(ptr[i], ptr[i + 1]):
            if not use[r]:
                continue
            if child[r] >= 0:
                for k in range(g):
                    parity[k] ^= marks_by_vertex[child[r], k]
            if slot[r] >= 0:
                parity[slot[r]] ^= True
        out[i] = parity.any()
    return out


@numba.njit(cache=True, nogil=True)
def _kruskal(a, b, n):  # pragma: no cover - compiled
    """Spanning forest of the graph on n nodes with edges (a[i], b[i]) of weight i: the
    edges Kruskal's rule keeps, taking them in order (the minimum spanning forest, unique
    because the weights are distinct); (k,) int64 edge indices, ascending."""
    root = np.arange(n)
    keep = np.empty(len(a), dtype=np.int64)
    count = 0
    for i in range(len(a)):
        x, y = a[i], b[i]
        while root[x] != x:
            root[x] = root[root[x]]
            x = root[x]
        while root[y] != y:
            root[y] = root[root[y]]
            y = root[y]
        if x != y:
            root[max(x, y)] = min(x, y)
            keep[count] = i
            count += 1
    return keep[:count]


@numba.njit(cache=True, nogil=True)
def _generator_marks(ends, parent, n):  # pragma: no cover - compiled
    """For each edge (ends (L, 2) int64), the vertices that are ancestors-or-self of exactly
    one of its two ends in the forest ``parent`` (n,): (L, n) bool."""
    marks = np.zeros((ends.shape[0], n), dtype=np.bool_)
    for row in range(ends.shape[0]):
        for end in range(2):
            v = ends[row, end]
            while v >= 0:
                marks[row, v] = not marks[row, v]
                v = parent[v]
    return marks


@numba.njit(cache=True, nogil=True)
def _propagate(order, parent, flips):  # pragma: no cover - compiled
    """side[:, v] = side[:, parent[v]] ^ flips[:, v] for v in ``order`` (parents first), roots
    False: each curve's crossing parity down the tree; flips (k, n) bool -> (k, n) bool."""
    side = np.zeros(flips.shape, dtype=np.bool_)
    for c in range(flips.shape[0]):
        for v in order:
            side[c, v] = side[c, parent[v]] ^ flips[c, v]
    return side


def _capped(n: int, faces: np.ndarray, edges: np.ndarray, counts: np.ndarray | None = None):
    """Faces and edges with a cone over every boundary loop; the mesh's edges come first.
    counts (e,): faces on each edge, if known. Returns faces, edges, vertex count and
    whether the result is a closed 2-manifold."""
    if counts is None:
        counts = edge_face_counts(faces, n)[1]
    if (counts > 2).any() or len(counts) != len(edges):
        return faces, edges, n, False
    boundary = edges[counts == 1]
    if not len(boundary):
        return faces, edges, n, True
    # boundary loops: components of the boundary edge graph, each vertex of degree 2
    degree = np.bincount(boundary.ravel(), minlength=n)
    if (degree[boundary.ravel()] != 2).any():
        return faces, edges, n, False
    graph = csr_matrix((np.ones(len(boundary)), (boundary[:, 0], boundary[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    loops, loop_of = np.unique(label[boundary[:, 0]], return_inverse=True)
    cone = n + loop_of
    fan = np.stack([boundary[:, 0], boundary[:, 1], cone], axis=1)
    used = np.unique(boundary.ravel())
    spokes = np.stack([used, n + np.searchsorted(loops, label[used])], axis=1)
    return (np.concatenate([faces, fan]), np.concatenate([edges, spokes]), n + len(loops), True)


# ----------------------------------------------------------------------------- slip margin

class SlipMargins:
    """Slip margins of closed rings (module doc), computed on demand, once per distinct ring.

    vertices (n, 3); edges (e, 2) the mesh's unique edges (sorted, u < w); component (n,)
    labels; centres, axes (n, 3) the balls' Z and A; paths: geocage.scores.winding.WindingPaths;
    non_separating (n,) bool (False where unknown); frames: (e1, e2), (n, 3) each;
    topology: a valid :class:`CutParity` (sides of all rings at once), or None (each
    ring's sides by connected components); slip_cone: degrees (module doc).
    Call it with centre indices (k,) -> margins (k,); :meth:`upper_bounds` likewise.
    """

    def __init__(self, vertices, edges, component, centres, axes, paths, non_separating, frames,
                 topology: CutParity | None = None, slip_cone: float = 0.0):
        self.slants = slide_slants(float(slip_cone))
        vertices, centres, axes, *frames = (np.ascontiguousarray(a, dtype=np.float64)
                                            for a in (vertices, centres, axes, *frames))
        self.vertices, self.edges, self.component = vertices, edges, component
        self.centres, self.axes, self.paths = centres, axes, paths
        self.non_separating = non_separating
        self.e1, self.e2 = frames
        self.topology = topology if topology is not None and topology.valid else None
        n = len(vertices)
        self.edge_keys = edges[:, 0] * n + edges[:, 1]
        self._rings: dict = {}  # ring key -> record (sides, their sizes, bound, margin)
        self._ring_of: dict = {}  # centre -> ring key
        # a ring is one piece of one plane: its plane and its lowest crossed edge identify it
        self._cross_keys = undirected_keys(paths.edge_u, paths.edge_w, n)
        self._lowest = np.full(n, -1, dtype=np.int64)
        has = np.diff(paths.ptr) > 0
        if has.any():
            self._lowest[has] = np.minimum.reduceat(self._cross_keys, paths.ptr[:-1][has])

    def _kind(self, centres: np.ndarray) -> np.ndarray:
        """0: open (margin 0), 1: non-separating closed (inf), 2: separating closed."""
        closed = self.paths.closed[centres]
        return np.where(~closed, 0, np.where(self.non_separating[centres], 1, 2))

    def _polygon(self, p: int) -> np.ndarray:
        return self.paths.plane_xy[self.paths.ptr[p]:self.paths.ptr[p + 1]]

    def _records(self, centres: np.ndarray) -> list:
        """The ring record of each centre (separating closed rings), made once per distinct ring."""
        if not len(centres):
            return []
        known = [self._ring_of.get(int(p)) for p in centres]
        if all(name is not None for name in known):
            return [self._rings[name] for name in known]
        rows = np.column_stack([self._lowest[centres].astype(np.float64), self.centres[centres], self.axes[centres]])
        unique, inverse = np.unique(rows, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        names = [row.tobytes() for row in unique]
        first = np.zeros(len(names), dtype=np.int64)
        first[inverse[::-1]] = np.arange(len(centres))[::-1]
        todo = [g for g, name in enumerate(names) if name not in self._rings]
        if todo:
            self._make(centres[first[todo]], [names[g] for g in todo])
        self._ring_of.update(zip(centres.tolist(), (names[g] for g in inverse)))
        return [self._rings[names[g]] for g in inverse]

    def _make(self, reps: np.ndarray, names: list) -> None:
        """Records of the rings of centres ``reps`` (k,), in blocks of at most BLOCK_VALUES
        ring-vertex values (the work is (k, n) arrays)."""
        block = max(1, BLOCK_VALUES // max(len(self.vertices), 1))
        for start in range(0, len(reps), block):
            self._make_block(reps[start:start + block], names[start:start + block])

    def _make_block(self, reps: np.ndarray, names: list) -> None:
        rows, index = self._crossings(reps)
        centres, e1, e2 = self.centres[reps], self.e1[reps], self.e2[reps]
        if self.topology is not None:  # sides, their reach and sizes in one compiled pass
            ptr, children = self.topology.crossed_tree_edges(rows, self.paths.edge_u[index],
                                                             self.paths.edge_w[index], len(reps))
            a_side, b_side, far, counts = ring_sides(*self.topology.tree_order, ptr, children, self.component,
                                                     self.component[reps], self.vertices, centres, e1, e2)
        else:
            sides = self._cut_components(reps, rows, index)
            members = self.component[None, :] == self.component[reps][:, None]    # (k, n)
            a_side, b_side = members & sides, members & ~sides
            far = farthest(self.vertices, centres, e1, e2, a_side, b_side)  # (k, 2)
            counts = np.stack([a_side.sum(axis=1), b_side.sum(axis=1)], axis=1)
        to_ring = distance_from_origin(self.paths.ptr, reps, self.paths.plane_xy)  # (k,)
        winds = winds_round(self.paths.swept[reps])
        # round Z a point within to_ring of Z is inside the ring, and one outside is at
        # most |x| - to_ring from it
        bound = np.where(winds & np.isfinite(far).all(axis=1),
                         np.maximum(0.0, far.min(axis=1) - to_ring), np.inf)
        for i, name in enumerate(names):
            self._rings[name] = {"p": int(reps[i]), "sides": (a_side[i], b_side[i]),
                                 "counts": (int(counts[i, 0]), int(counts[i, 1])), "to_ring": float(to_ring[i]),
                                 "winds": bool(winds[i]), "bound": float(bound[i]), "margin": None}

    def _crossings(self, reps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The crossings of the rings of centres reps (k,), each once (a loop's last one
        repeats its first): their ring (t,) and their rows in the paths (t,)."""
        return unique_crossings(self.paths.ptr, self.paths.closed, reps)

    def _cut_components(self, reps: np.ndarray, rows: np.ndarray, index: np.ndarray) -> np.ndarray:
        """(k, n) bool: each ring's side of every vertex, by the connected components of the
        edge graph without the ring's crossed edges (where no CutParity is valid)."""
        paths = self.paths
        n = len(self.vertices)
        out = np.zeros((len(reps), n), dtype=bool)
        for i in range(len(reps)):
            mine = index[rows == i]
            kept = self.edges[~np.isin(self.edge_keys, self._cross_keys[mine])]
            _, label = connected_components(csr_matrix((np.ones(len(kept)), (kept[:, 0], kept[:, 1])),
                                                       shape=(n, n)), directed=False)
            out[i] = label == label[paths.edge_u[mine[0]]]
        return out

    def upper_bounds(self, centres) -> np.ndarray:
        """(k,) upper bounds of the margins: exact 0 / inf for open / non-separating rings;
        for separating rings round Z, the smaller over the two sides of (the farthest
        projected vertex of the side - the ring's distance from Z); inf otherwise."""
        centres = np.asarray(centres, dtype=np.int64)
        kind = self._kind(centres)
        out = np.where(kind == 0, 0.0, np.inf)
        pick = np.nonzero(kind == 2)[0]
        out[pick] = [record["bound"] for record in self._records(centres[pick])]
        return out

    def __call__(self, centres, floor: float = -np.inf) -> np.ndarray:
        """Margins (k,) of centres (k,); a margin below ``floor`` may come back as any value
        below ``floor`` (the lazy ranking needs no more: such a ring cannot win)."""
        centres = np.asarray(centres, dtype=np.int64)
        kind = self._kind(centres)
        out = np.where(kind == 0, 0.0, np.inf)
        pick = np.nonzero(kind == 2)[0]
        out[pick] = [self._margin(record, floor) for record in self._records(centres[pick])]
        return out

    def margin(self, p: int) -> float:
        """The slip margin of centre p's ring (module doc)."""
        return float(self(np.array([p]))[0])

    def _margin(self, record: dict, floor: float = -np.inf) -> float:
        """The exact margin, or (when it is below ``floor``) a value of it below ``floor``: the
        smaller side first (module doc; :mod:`geocage.scores.slip`)."""
        if record["margin"] is not None:
            return record["margin"]
        if record.get("below", np.inf) <= floor:
            return record["below"]
        p = record["p"]
        value = ring_margin(self.vertices, self.centres[p], self.e1[p], self.e2[p], self.axes[p], *record["sides"],
                            *record["counts"], self._polygon(p), record["to_ring"], record["winds"], self.slants, floor)
        if value < floor:
            record["below"] = value
            return value
        record["margin"] = value
        return value


# ----------------------------------------------------------------------------- closed rings

def holdable_winding(winding: np.ndarray, paths, non_separating: np.ndarray, min_ring: float) -> np.ndarray:
    """W under the holdable rule (module doc): a closed ring keeps 2 pi if it winds round Z
    or is a non-separating ring at least ``min_ring`` long (object units), else its swept
    angle; open paths keep ``winding``. (n,) float64."""
    winds = winds_round(paths.swept)
    handle = non_separating & (paths.perimeter >= min_ring)
    out = np.asarray(winding, dtype=np.float64).copy()
    out[paths.closed] = np.where((winds | handle)[paths.closed], TWO_PI, paths.swept[paths.closed])
    return out


def winds_round(swept: np.ndarray) -> np.ndarray:
    """Closed loops that wind round Z: swept angle (k,) float64 >= 2 pi - WIND_TOL; (k,) bool."""
    return swept >= TWO_PI - WIND_TOL


def bends_toward_hand(vertices: np.ndarray, centres: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(Z_r(p) - x_p) . n_p > 0: the ball's centre of mass lies outside p; (n,) bool."""
    return np.einsum("ij,ij->i", centres - vertices, normals) > 0.0
