"""Compiled kernels (numba) of the winding-path walk in :mod:`geocage.scores.winding`.

The numpy versions there (``seed_faces_numpy``, ``walk_chains_numpy``) advance every centre
one step per numpy call, so their cost is the longest path's number of steps times a few dozen
array operations, whatever the mesh's size; these walk one centre after another in compiled
loops. They are the same definitions with the same float operations in the same order, so
every seed face, crossed edge and height is bit for bit what the numpy versions give (tests
compare them on every Table I remesh):

* a height is ``((x_v a_x + y_v a_y) + z_v a_z) - Z . A`` (``_Planes`` in winding.py);
* ball membership reads :class:`~geocage.scores.geodesic.BallSets`'s packed words through its
  node map, as ``contains_keyed`` does;
* the two walkers of a centre advance in lock step, and meet as in ``walk_chains_numpy``:
  a walker whose next face is where the other stands, or the backward one whose next face is
  the forward one's next face in the same step, stops and closes the loop.

Arrays in, arrays out; indices int64, heights float64.
"""

from __future__ import annotations

import numba
import numpy as np

STALLED = -2  # seed of a centre whose descent stalled (winding.py finds its seed another way)
PIECE_GROUPS = 8  # groups of centres that share their traced pieces (winding.walk_groups: the largest)


@numba.njit(cache=True, nogil=True, inline="always")
def _inside(node_map, words, cluster_of, bit_of, p, v):  # pragma: no cover - compiled
    """Vertex v lies in the ball of centre p."""
    node = node_map[cluster_of[p], v]
    if node < 0:
        return False
    bit = bit_of[p]
    return ((words[node, bit // 64] >> np.uint64(bit % 64)) & np.uint64(1)) == np.uint64(1)


@numba.njit(cache=True, nogil=True, inline="always")
def _height(x, y, z, ax, ay, az, offset, p, v):  # pragma: no cover - compiled
    """Height of vertex v over the plane of centre p (winding._Planes, same operations)."""
    return x[v] * ax[p] + y[v] * ay[p] + z[v] * az[p] - offset[p]


@numba.njit(cache=True, nogil=True, inline="always")
def _third(code, face_flat):  # pragma: no cover - compiled
    """The slot j of the crossed edge in the face across it (``code`` = 3 * face + j) and that
    face's third vertex."""
    j = code % 3
    return j, face_flat[code - j + (j + 2) % 3]


@numba.njit(cache=True, nogil=True, inline="always")
def _next_edge(j, third, d_t, e_u, e_w, h_u, h_w):  # pragma: no cover - compiled
    """A walker's next crossing edge after it crossed edge (e_u, e_w) (heights h_u, h_w) into the
    face where that edge has slot j: (u, third) when the third vertex (height d_t) is on w's
    side, else (third, w). Returns the new slot, ends and heights."""
    if (d_t >= 0.0) == (h_w >= 0.0):
        return (j + 1) % 3, e_u, third, h_u, d_t
    return (j + 2) % 3, third, e_w, d_t, h_w


@numba.njit(cache=True, nogil=True, inline="always")
def _put_row(ints, heights, count, c, forward, step, e_u, e_w, h_u, h_w):  # pragma: no cover - compiled
    """Row ``count`` of the walk: [who, forward, u, w, step] and [d_u, d_w]."""
    ints[0, count], ints[1, count], ints[2, count], ints[3, count], ints[4, count] = c, forward, e_u, e_w, step
    heights[0, count], heights[1, count] = h_u, h_w


@numba.njit(cache=True, nogil=True)
def seed_kernel(x, y, z, ax, ay, az, offset, neighbours, faces, around_first, around_face,
                node_map, words, cluster_of, bit_of):  # pragma: no cover - compiled
    """Seed face of every centre by the descent of ``winding.seed_faces_numpy``; (n,) int64,
    -1 when the ball has none, STALLED where the descent stalls at a local minimum of |d|.

    x, y, z, ax, ay, az, offset : (n,) float64, vertex coordinates, the centres' axes and
    Z . A ; neighbours : (n + 1, d + 1) int64 (MeshGraph.neighbours) ; faces : (m, 3) int64 ;
    around_first (n + 1,), around_face (3 m,) int64: faces round each vertex (CSR) ;
    node_map, words, cluster_of, bit_of : the BallSets arrays.
    """
    n, m, width = len(x), faces.shape[0], neighbours.shape[1]
    seed = np.full(n, -1, dtype=np.int64)
    for p in range(n):
        q = p
        h_q = _height(x, y, z, ax, ay, az, offset, p, q)
        while True:
            other_side = False
            low, nearest = np.inf, n
            for slot in range(1, width):
                s = neighbours[q, slot]
                a = np.inf
                if s < n and _inside(node_map, words, cluster_of, bit_of, p, s):
                    h = _height(x, y, z, ax, ay, az, offset, p, s)
                    if (h >= 0.0) != (h_q >= 0.0):
                        other_side = True
                    a = abs(h)
                if a < low or (a == low and s < nearest):
                    low, nearest = a, s
            if other_side:
                best = m
                for index in range(around_first[q], around_first[q + 1]):
                    f = around_face[index]
                    if f >= best:
                        continue
                    positive, inside = 0, True
                    for corner in range(3):
                        v = faces[f, corner]
                        if not _inside(node_map, words, cluster_of, bit_of, p, v):
                            inside = False
                            break
                        if _height(x, y, z, ax, ay, az, offset, p, v) >= 0.0:
                            positive += 1
                    if inside and 0 < positive < 3:
                        best = f
                if best < m:
                    seed[p] = best
                    break
            if low < abs(h_q):
                q = nearest
                h_q = _height(x, y, z, ax, ay, az, offset, p, q)
            else:
                seed[p] = STALLED
                break
    return seed


@numba.njit(cache=True, nogil=True)
def walk_kernel(seed, p, k, u, w, d_u, d_w, face_flat, twin_code, x, y, z, ax, ay, az, offset,
                node_map, words, cluster_of, bit_of, group):  # pragma: no cover - compiled
    """Walk both ways from every seed face until each chain ends or its walkers meet
    (``winding.walk_chains_numpy``, one centre at a time).

    seed : (n,) int64 ; p : (s,) int64, centres with a seed ; k, u, w, d_u, d_w : (2 s,) the
    seeds' exit edges then their entry edges (winding._SeedEdges) ; face_flat : (3 m,) int64 ;
    twin_code : (3 m,) int64, 3 * twin face + slot of the reversed edge there, -1 for none ;
    group : (n,) int64, centres whose balls are their whole component and whose planes are
    bit for bit the same share a group number in [0, PIECE_GROUPS), -1 for the others.
    Returns the walk's rows, ints (5, r) int64 [who, forward, u, w, step] and heights (2, r)
    float64 [d_u, d_w], in walker order, then step order; and closed (n,) bool.

    Centres of a group cut the same pieces of their component with the same plane: each piece
    is traced once (:func:`_pieces`) and a centre whose seed lies on it gets the rows its two
    walkers would find, by stepping along the traced piece (:func:`_replay`).
    """
    closed = np.zeros(len(seed), dtype=np.bool_)
    pieces = _pieces(seed, p, k, u, w, d_u, d_w, face_flat, twin_code, x, y, z, ax, ay, az, offset, group)
    arrays = (seed, p, k, u, w, d_u, d_w, face_flat, twin_code, x, y, z, ax, ay, az, offset, node_map, words,
              cluster_of, bit_of, group) + pieces
    # twice: first counting the rows, then filling arrays of that size
    count = _walk_centres(np.empty((5, 0), dtype=np.int64), np.empty((2, 0)), closed, False, *arrays)
    ints, heights = np.empty((5, count), dtype=np.int64), np.empty((2, count))
    _walk_centres(ints, heights, closed, True, *arrays)
    return ints, heights, closed


@numba.njit(cache=True, nogil=True)
def _trace(face, slot, e_u, e_w, h_u, h_w, stop_face, face_flat, twin_code, x, y, z, ax, ay, az, offset, c,
           out_face, out_edge, out_height):  # pragma: no cover - compiled
    """Follow the plane of centre c from ``face`` across the edge in ``slot`` (ends e_u, e_w,
    heights h_u, h_w) face by face, as a walker of a whole-component ball does (the same
    steps as :func:`_walk_centres`, no membership test): out_face[t] is the t-th face
    entered, out_edge[t] (ends) and out_height[t] its next crossing edge as the walker
    holds it. Stops before entering ``stop_face`` or at an edge without a twin. Returns the
    number of faces entered, whether it came back to ``stop_face``, and False if the buffers
    overflowed (a face entered twice: not a simple loop)."""
    n = 0
    while True:
        code = twin_code[face * 3 + slot]
        if code < 0:
            return n, False, True
        nxt = code // 3
        if nxt == stop_face:
            return n, True, True
        if n == len(out_face):
            return n, False, False
        j, third = _third(code, face_flat)
        face = nxt
        slot, e_u, e_w, h_u, h_w = _next_edge(j, third, _height(x, y, z, ax, ay, az, offset, c, third),
                                              e_u, e_w, h_u, h_w)
        out_face[n] = face
        out_edge[n, 0], out_edge[n, 1] = e_u, e_w
        out_height[n, 0], out_height[n, 1] = h_u, h_w
        n += 1


@numba.njit(cache=True, nogil=True)
def _pieces(seed, p, k, u, w, d_u, d_w, face_flat, twin_code, x, y, z, ax, ay, az, offset,
            group):  # pragma: no cover - compiled
    """Trace every piece of plane and surface that a grouped centre's seed lies on, once per
    group. Piece q's faces in walking order are positions 0..length[q] - 1; its crossing
    edge j (rows start[q] + j of ``edge``, ends on the plane's positive then negative side,
    and of ``height``) is the exit edge of face j (across which the backward walker leaves
    it), and edge ``length[q]`` the last face's entry edge. Returns piece (G, m) and
    position (G, m) of each face (-1: none; G the groups in use), start, length (P,) int64,
    loop (P,) bool, edge (E, 2) int64 and height (E, 2) float64."""
    m, s = len(twin_code) // 3, len(p)
    groups = max(group.max(), -1) + 1 if len(group) else 0  # the groups in use (none: tables of no rows)
    piece = np.full((groups, m), -1, dtype=np.int64)
    position = np.full((groups, m), -1, dtype=np.int64)
    start = np.zeros(groups * m + 1, dtype=np.int64)
    length = np.zeros(groups * m, dtype=np.int64)
    loop = np.zeros(groups * m, dtype=np.bool_)
    edge = np.empty((groups * (2 * m + 1), 2), dtype=np.int64)
    height = np.empty((groups * (2 * m + 1), 2))
    room = m if groups else 0  # the traces' buffers
    ahead_face, behind_face = np.empty(room, dtype=np.int64), np.empty(room, dtype=np.int64)
    ahead_edge, behind_edge = np.empty((room, 2), dtype=np.int64), np.empty((room, 2), dtype=np.int64)
    ahead_height, behind_height = np.empty((room, 2)), np.empty((room, 2))
    n_pieces, used = 0, 0
    for i in range(s):
        c = p[i]
        g, f0 = group[c], seed[c]
        if g < 0 or position[g, f0] >= 0:
            continue
        arrays = (face_flat, twin_code, x, y, z, ax, ay, az, offset, c)
        back, fore = i, i + s
        a, closes, fits = _trace(f0, k[fore], u[fore], w[fore], d_u[fore], d_w[fore], f0, *arrays,
                                 ahead_face, ahead_edge, ahead_height)
        b = 0
        if fits and not closes:
            b, _, fits = _trace(f0, k[back], u[back], w[back], d_u[back], d_w[back], f0, *arrays,
                                behind_face, behind_edge, behind_height)
        if not fits:
            continue  # not a simple piece: its centres are walked
        size = a + b + 1
        q = n_pieces
        n_pieces += 1
        start[q], length[q], loop[q] = used, size, closes
        # faces: behind (farthest first), the seed, ahead; edges: each face's exit edge, then the last's entry
        for t in range(b):
            j = b - 1 - t
            piece[g, behind_face[j]], position[g, behind_face[j]] = q, t
            edge[used + t, 0], edge[used + t, 1] = behind_edge[j, 0], behind_edge[j, 1]
            height[used + t, 0], height[used + t, 1] = behind_height[j, 0], behind_height[j, 1]
        piece[g, f0], position[g, f0] = q, b
        edge[used + b, 0], edge[used + b, 1] = u[back], w[back]
        height[used + b, 0], height[used + b, 1] = d_u[back], d_w[back]
        # the forward walker holds its edges negative end first: an entry edge is the next face's exit edge
        edge[used + b + 1, 0], edge[used + b + 1, 1] = w[fore], u[fore]
        height[used + b + 1, 0], height[used + b + 1, 1] = d_w[fore], d_u[fore]
        for t in range(a):
            f = ahead_face[t]
            piece[g, f], position[g, f] = q, b + 1 + t
            edge[used + b + 2 + t, 0], edge[used + b + 2 + t, 1] = ahead_edge[t, 1], ahead_edge[t, 0]
            height[used + b + 2 + t, 0], height[used + b + 2 + t, 1] = ahead_height[t, 1], ahead_height[t, 0]
        used += size + 1
    return piece, position, start, length, loop, edge, height


@numba.njit(cache=True, nogil=True)
def _replay(c, at, size, loops, edge, height, ints, heights, count, store):  # pragma: no cover - compiled
    """The rows the two walkers of centre c find from the face at position ``at`` of a traced
    piece (``size`` faces, a loop or not; its edges and heights from row 0 of ``edge`` and
    ``height``), stepping and meeting exactly as in :func:`_walk_centres`, positions standing
    for faces. Writes them at row ``count`` if ``store``; returns the new row count and
    whether the path closed."""
    back, fore = at, at
    active_back, active_fore = True, True
    step, closes = 0, False
    next_back, next_fore = -1, -1
    while active_back or active_fore:
        if active_back:
            next_back = (back - 1) % size if loops else back - 1
        if active_fore:
            next_fore = (fore + 1) % size if loops else (fore + 1 if fore + 1 < size else -1)
        wanted_forward = next_fore if active_fore else -1
        meet_back = active_back and (next_back == fore or next_back == wanted_forward)
        meet_fore = active_fore and next_fore == back
        if active_back:
            if next_back < 0 or meet_back:
                closes = closes or next_back >= 0
                active_back = False
            else:
                back = next_back
                if store:  # the face's exit edge, positive end first
                    _put_row(ints, heights, count, c, 0, step, edge[back, 0], edge[back, 1], height[back, 0],
                             height[back, 1])
                count += 1
        if active_fore:
            if next_fore < 0 or meet_fore:
                closes = closes or next_fore >= 0
                active_fore = False
            else:
                fore = next_fore
                j = (fore + 1) % size if loops else fore + 1
                if store:  # the face's entry edge, negative end first
                    _put_row(ints, heights, count, c, 1, step, edge[j, 1], edge[j, 0], height[j, 1], height[j, 0])
                count += 1
        step += 1
    return count, closes


@numba.njit(cache=True, nogil=True)
def _walk_centres(ints, heights, closed, store, seed, p, k, u, w, d_u, d_w, face_flat, twin_code,
                  x, y, z, ax, ay, az, offset, node_map, words, cluster_of, bit_of, group,
                  piece, position, start, length, piece_loop, edge, height):  # pragma: no cover - compiled
    """Walk every centre (or replay its traced piece, see :func:`walk_kernel`); write its rows
    into ``ints`` and ``heights`` if ``store``, and whether its path closes into ``closed``.
    Returns the number of rows."""
    s, count = len(p), 0
    face = np.empty(2, dtype=np.int64)
    slot = np.empty(2, dtype=np.int64)
    end_u = np.empty(2, dtype=np.int64)
    end_w = np.empty(2, dtype=np.int64)
    h_u = np.empty(2)
    h_w = np.empty(2)
    active = np.empty(2, dtype=np.bool_)
    code = np.empty(2, dtype=np.int64)
    nxt = np.empty(2, dtype=np.int64)
    meet = np.empty(2, dtype=np.bool_)
    for i in range(s):
        c = p[i]
        g = group[c]
        if g >= 0 and position[g, seed[c]] >= 0:
            q = piece[g, seed[c]]
            count, closed[c] = _replay(c, position[g, seed[c]], length[q], piece_loop[q], edge[start[q]:],
                                       height[start[q]:], ints, heights, count, store)
            continue
        for direction in range(2):  # 0: backward, across exit edges (row i); 1: forward (row s + i)
            row = i + direction * s
            face[direction], slot[direction] = seed[c], k[row]
            end_u[direction], end_w[direction] = u[row], w[row]
            h_u[direction], h_w[direction] = d_u[row], d_w[row]
            active[direction] = True
        step, loop = 0, False
        while active[0] or active[1]:
            for direction in range(2):
                if active[direction]:
                    code[direction] = twin_code[face[direction] * 3 + slot[direction]]
                    nxt[direction] = code[direction] // 3 if code[direction] >= 0 else -1
            # forward's next face is where backward stands, or both want the same face (backward yields)
            wanted_forward = nxt[1] if active[1] else -1
            meet[0] = active[0] and (nxt[0] == face[1] or nxt[0] == wanted_forward)
            meet[1] = active[1] and nxt[1] == face[0]
            for direction in range(2):
                if not active[direction]:
                    continue
                if code[direction] < 0 or meet[direction]:
                    loop = loop or code[direction] >= 0
                    active[direction] = False
                    continue
                j, third = _third(code[direction], face_flat)
                if not _inside(node_map, words, cluster_of, bit_of, c, third):
                    active[direction] = False
                    continue
                face[direction] = nxt[direction]
                slot[direction], end_u[direction], end_w[direction], h_u[direction], h_w[direction] = _next_edge(
                    j, third, _height(x, y, z, ax, ay, az, offset, c, third), end_u[direction], end_w[direction],
                    h_u[direction], h_w[direction])
                if store:
                    _put_row(ints, heights, count, c, direction, step, end_u[direction], end_w[direction],
                             h_u[direction], h_w[direction])
                count += 1
            step += 1
        closed[c] = loop
    return count


@numba.njit(cache=True, nogil=True)
def path_kernel(w_who, w_forward, w_u, w_w, w_du, w_dw, w_step, s_p, s_u, s_w, s_du, s_dw, closed,
                x, y, z, centres, e1, e2):  # pragma: no cover - compiled
    """The crossings of every path in path order (``winding._path_order``, ``_plane_coordinates``,
    ``_nearer_ends`` and ``_in_path_order`` of the numpy reference, the same operations).

    w_* : (r,) the walk's rows (who, forward, u, w, d_u, d_w, step) ; s_p : (s,) the centres with
    a seed ; s_u, s_w, s_du, s_dw : (2 s,) their exit edges, then their entry edges ; closed :
    (n,) bool ; x, y, z : (n,) float64 ; centres, e1, e2 : (n, 3) float64 (Z and the plane
    frames). Returns ptr (n + 1,) and length (n,) int64, and in path order (t,) the path vertex,
    the crossed edge's ends u and w (int64) and the crossing point's plane coordinates x and y
    (float64); a closed loop's last row a copy of its first.
    """
    n, r, s = len(closed), len(w_who), len(s_p)
    n_back = np.zeros(n, dtype=np.int64)
    length = np.zeros(n, dtype=np.int64)
    for i in range(r):
        length[w_who[i]] += 1
        if w_forward[i] == 0:
            n_back[w_who[i]] += 1
    for i in range(s):
        length[s_p[i]] += 2
    ptr = np.zeros(n + 1, dtype=np.int64)
    for c in range(n):
        ptr[c + 1] = ptr[c] + length[c]
    total = ptr[n]
    path = np.empty(total, dtype=np.int64)
    cross_u = np.empty(total, dtype=np.int64)
    cross_w = np.empty(total, dtype=np.int64)
    plane_x = np.empty(total)
    plane_y = np.empty(total)
    for i in range(r + 2 * s):
        if i < r:
            c, u, w, d_u, d_w = w_who[i], w_u[i], w_w[i], w_du[i], w_dw[i]
            place = n_back[c] + 2 + w_step[i] if w_forward[i] == 1 else n_back[c] - 1 - w_step[i]
        else:
            j = i - r
            c, u, w, d_u, d_w = s_p[j % s], s_u[j], s_w[j], s_du[j], s_dw[j]
            place = n_back[c] + (0 if j < s else 1)
        size = length[c]
        if closed[c] and place < size - 1:  # a loop starts at its seed's exit edge
            place = (place - n_back[c]) % (size - 1)
        place += ptr[c]
        gap = d_u - d_w
        t = d_u / gap if gap != 0 else 0.5
        t = min(max(t, 0.0), 1.0)
        along_x, along_y = 0.0, 0.0
        for axis in range(3):
            coordinate = x if axis == 0 else (y if axis == 1 else z)
            q = coordinate[u] + t * (coordinate[w] - coordinate[u]) - centres[c, axis]
            along_x += q * e1[c, axis]
            along_y += q * e2[c, axis]
        a_u, a_w = abs(d_u), abs(d_w)
        path[place] = w if (a_w < a_u or (a_w == a_u and w < u)) else u
        cross_u[place], cross_w[place] = u, w
        plane_x[place], plane_y[place] = along_x, along_y
    for c in range(n):
        if closed[c]:
            first, last = ptr[c], ptr[c + 1] - 1
            path[last], cross_u[last], cross_w[last] = path[first], cross_u[first], cross_w[first]
            plane_x[last], plane_y[last] = plane_x[first], plane_y[first]
    return ptr, length, path, cross_u, cross_w, plane_x, plane_y


@numba.njit(cache=True, nogil=True, inline="always")
def _wrap(angle):  # pragma: no cover - compiled
    """winding._wrap: a difference of polar angles brought to [-pi, pi)."""
    two_pi = 2.0 * np.pi
    if angle >= np.pi:
        return angle - two_pi
    if angle < -np.pi:
        return angle + two_pi
    return angle


@numba.njit(cache=True, nogil=True)
def angles_kernel(theta, plane_x, plane_y, ptr, closed, has_seed):  # pragma: no cover - compiled
    """``winding._winding_angles`` of the numpy reference, the same operations in the same order:
    the endpoint and swept winding angles and the perimeter of every path, three (n,) float64.

    theta, plane_x, plane_y : (t,) float64 in path order ; ptr : (n + 1,) int64 ; closed,
    has_seed : (n,) bool."""
    n = len(closed)
    two_pi = 2.0 * np.pi
    endpoints = np.full(n, np.pi)
    swept = np.empty(n)
    perimeter = np.empty(n)
    for c in range(n):
        sweep, around = 0.0, 0.0
        for i in range(ptr[c], ptr[c + 1] - 1):
            sweep += _wrap(theta[i + 1] - theta[i])
            around += np.hypot(plane_x[i + 1] - plane_x[i], plane_y[i + 1] - plane_y[i])
        swept[c] = min(abs(sweep), two_pi)
        perimeter[c] = around
        if closed[c]:
            endpoints[c] = two_pi
        elif has_seed[c]:
            endpoints[c] = two_pi - abs(_wrap(theta[ptr[c + 1] - 1] - theta[ptr[c]]))
    return endpoints, swept, perimeter


@numba.njit(cache=True, nogil=True)
def distinct_ends_kernel(ptr, path):  # pragma: no cover - compiled
    """``winding._distinct_ends`` in a compiled loop: each path's first vertex (-1 when
    empty) and the row of its last entry that differs from it (-1 if none); two (n,) int64.

    ptr : (n + 1,) int64 ; path : (t,) int64, the path vertices in path order."""
    n = len(ptr) - 1
    first_vertex = np.full(n, -1, dtype=np.int64)
    last_index = np.full(n, -1, dtype=np.int64)
    for c in range(n):
        if ptr[c + 1] == ptr[c]:
            continue
        first_vertex[c] = path[ptr[c]]
        for i in range(ptr[c + 1] - 1, ptr[c], -1):
            if path[i] != first_vertex[c]:
                last_index[c] = i
                break
    return first_vertex, last_index


@numba.njit(cache=True, nogil=True)
def nearest_face_kernel(centre, start, count, pair_face, faces, centroid, vertices,
                        node_map, words, cluster_of, bit_of):  # pragma: no cover - compiled
    """The candidate face whose centroid is nearest to each centre, among those with all
    three corners in its ball (``winding._nearest_crossing_faces``, the same squared
    distances: ((dx^2 + dy^2) + dz^2), as numpy sums a row; ties to the lower face).

    centre : (k,) int64 ; start, count : (k,) int64, each centre's candidates are
    pair_face[start:start + count] ; faces : (m, 3) int64 ; centroid : (m, 3) float64 ;
    vertices : (n, 3) float64 ; the BallSets arrays. Returns (k,) int64, -1 where none is in
    the ball.
    """
    out = np.full(len(centre), -1, dtype=np.int64)
    for j in range(len(centre)):
        p = centre[j]
        best_gap, best_face = np.inf, -1
        for r in range(start[j], start[j] + count[j]):
            f = pair_face[r]
            if not (_inside(node_map, words, cluster_of, bit_of, p, faces[f, 0])
                    and _inside(node_map, words, cluster_of, bit_of, p, faces[f, 1])
                    and _inside(node_map, words, cluster_of, bit_of, p, faces[f, 2])):
                continue
            dx = centroid[f, 0] - vertices[p, 0]
            dy = centroid[f, 1] - vertices[p, 1]
            dz = centroid[f, 2] - vertices[p, 2]
            gap = (dx * dx + dy * dy) + dz * dz
            if best_face < 0 or gap < best_gap or (gap == best_gap and f < best_face):
                best_gap, best_face = gap, f
        out[j] = best_face
    return out
