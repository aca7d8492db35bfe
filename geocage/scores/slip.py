"""The slip margin of one side of a closed ring: how far the ring would have to grow in its
plane to let that side slide through it (the S^1 tie-break of ``holdable``, see
:mod:`geocage.scores.ranking`).

Everything is in the ring's plane Pi, relative to the ball's centre Z: a side is given by its
vertices' coordinates (x, y) in Pi, their heights h over Pi and rho = |(x, y)|; the ring by
its crossing-point polygon (m + 1, 2), closed (last = first). A slide along
d = cos(t) A + sin(t) u (u in Pi) moves a vertex's projection onto Pi to
(x, y) - h tan(t) u: its *slant* tan(t) u, (2,).

The margin of a side is min over slants of max over the side's projected vertices outside
the polygon of their distance to it (0 when none is outside). :func:`side_margin` finds it
best-first and exactly with a compiled kernel (numba): every value it returns is a distance
that the plain numpy reference (:func:`outside_distances`, kept for tests) computes with
the same float operations in the same order. Round Z a point is tested only if it can be
farther outside than the largest distance found: at most |p| - (the polygon's nearest
radius in p's angular sector) (:func:`_sector_radii`).

A ring's margin is the smaller of its two sides' (:func:`ring_margin`, from the mesh's 3D
vertices, each side's plane coordinates gathered only when it is reached);
:func:`ring_sides` splits the vertices of many rings into their sides, with each side's
farthest vertex from Z (the lazy ranking's upper bound) and its size.
"""

from __future__ import annotations

import numba
import numpy as np

SLIP_TILT_STEP = 10.0  # degrees between the tilts of the slide directions tried (holdable, slip_cone > 0)
SLIP_AZIMUTHS = 12     # slide directions tried at each tilt, evenly round A
SLIP_BOUND_POINTS = 32  # a side's farthest and highest points that bound its slides from below
SECTORS = 64  # angular sectors round Z of a ring's nearest-radius table (the slides' shortcut)


def slide_slants(cone_deg: float) -> np.ndarray:
    """(k, 2) tan(t) (cos(a), sin(a)) of the slide directions d = cos(t) A + sin(t) (cos(a) e1 +
    sin(a) e2) that the slip margin tries: (0, 0) (d = A) first, then tilts t every
    SLIP_TILT_STEP degrees up to ``cone_deg``, SLIP_AZIMUTHS azimuths a each. A vertex at
    height h over Pi, at (x, y) in Pi, projects along d onto Pi at (x, y) - h * slant
    (the ring lies in Pi, so its polygon stays as it is)."""
    if not 0.0 <= cone_deg < 90.0:
        raise ValueError(f"slip_cone must be in [0, 90) degrees, got {cone_deg!r}")
    tilts = np.radians(np.arange(SLIP_TILT_STEP, cone_deg + 1e-9, SLIP_TILT_STEP))
    azimuths = 2.0 * np.pi * np.arange(SLIP_AZIMUTHS) / SLIP_AZIMUTHS
    rims = np.stack([np.cos(azimuths), np.sin(azimuths)], axis=1)                  # (azimuths, 2)
    slants = (np.tan(tilts)[:, None, None] * rims[None]).reshape(-1, 2)
    return np.vstack([np.zeros((1, 2)), slants])


# ----------------------------------------------------------------------------- numpy reference

def point_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd rule. points (k, 2), polygon (m + 1, 2) closed (last = first) -> (k,) bool."""
    a, b = polygon[:-1], polygon[1:]
    x, y = points[:, :1], points[:, 1:]
    straddle = (a[None, :, 1] > y) != (b[None, :, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = a[None, :, 0] + (y - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (b[None, :, 1] - a[None, :, 1])
    return (straddle & (x < at)).sum(axis=1) % 2 == 1


def distance_to_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Distance of each point to the closed polyline; points (k, 2), polygon (m + 1, 2) -> (k,)."""
    ax, ay = polygon[:-1, 0], polygon[:-1, 1]
    abx, aby = polygon[1:, 0] - ax, polygon[1:, 1] - ay
    length2 = np.maximum(abx * abx + aby * aby, 1e-300)
    px, py = points[:, :1], points[:, 1:]
    apx, apy = px - ax, py - ay                                            # (k, m)
    t = np.clip((apx * abx + apy * aby) / length2, 0.0, 1.0)
    dx, dy = px - (ax + t * abx), py - (ay + t * aby)
    return np.sqrt(dx * dx + dy * dy).min(axis=1)


def outside_distances(x, y, h, polygon, slants) -> np.ndarray:
    """(d,) every slant's largest outside distance over all the side's points, by brute force
    (numpy; the definition :func:`side_margin` must reproduce bit for bit)."""
    out = np.zeros(len(slants))
    for d, (sx, sy) in enumerate(slants):
        points = np.column_stack([x - sx * h, y - sy * h])
        outside = points[~point_in_polygon(points, polygon)]
        if len(outside):
            out[d] = distance_to_polygon(outside, polygon).max()
    return out


# ----------------------------------------------------------------------------- compiled kernel

@numba.njit(cache=True, nogil=True)
def _beyond(px, py, polygon, best):  # pragma: no cover - compiled
    """The point's distance to the polygon if it is outside and farther than ``best``, else -1.
    Segment distances as distance_to_polygon computes them (same operations, same order)."""
    m = polygon.shape[0] - 1
    nearest = np.inf
    for j in range(m):
        ax, ay = polygon[j, 0], polygon[j, 1]
        abx, aby = polygon[j + 1, 0] - ax, polygon[j + 1, 1] - ay
        length2 = max(abx * abx + aby * aby, 1e-300)
        t = ((px - ax) * abx + (py - ay) * aby) / length2
        t = min(max(t, 0.0), 1.0)
        dx, dy = px - (ax + t * abx), py - (ay + t * aby)
        distance = np.sqrt(dx * dx + dy * dy)
        if distance <= best:
            return -1.0  # cannot raise the largest distance found
        nearest = min(nearest, distance)
    inside = False
    for j in range(m):
        ay, by = polygon[j, 1], polygon[j + 1, 1]
        if (ay > py) != (by > py):
            ax = polygon[j, 0]
            at = ax + (py - ay) * (polygon[j + 1, 0] - ax) / (by - ay)
            if px < at:
                inside = not inside
    return -1.0 if inside else nearest


@numba.njit(cache=True, nogil=True)
def _sector(px, py):  # pragma: no cover - compiled
    """The sector (0 .. SECTORS - 1) of the direction (px, py) != 0, by its pseudo-angle
    (|y| / (|x| + |y|) per quadrant, in [0, 4): monotone in the angle, no arctan)."""
    q = abs(py) / (abs(px) + abs(py))
    if py >= 0.0:
        t = q if px >= 0.0 else 2.0 - q
    else:
        t = 2.0 + q if px < 0.0 else 4.0 - q
    return min(int(t * (SECTORS / 4.0)), SECTORS - 1)


@numba.njit(cache=True, nogil=True)
def _sector_radii(polygon, to_ring):  # pragma: no cover - compiled
    """(SECTORS,) for a polygon round Z: in each sector, a lower bound of the distance from Z
    of the polygon's points in that sector (every segment's distance from Z, entered in the
    sectors it spans and one more on each side, against rounding); to_ring where no segment
    enters. A ray from Z to a point p outside meets the polygon at some q in p's sector, so
    p is at most |p| - radii[sector(p)] from the polygon."""
    radii = np.full(SECTORS, np.inf)
    for j in range(polygon.shape[0] - 1):
        ax, ay = polygon[j, 0], polygon[j, 1]
        bx, by = polygon[j + 1, 0], polygon[j + 1, 1]
        abx, aby = bx - ax, by - ay
        t = min(max(-(ax * abx + ay * aby) / max(abx * abx + aby * aby, 1e-300), 0.0), 1.0)
        cx, cy = ax + t * abx, ay + t * aby
        nearest = np.sqrt(cx * cx + cy * cy)
        cross = ax * by - ay * bx
        if cross == 0.0 or (ax == 0.0 and ay == 0.0) or (bx == 0.0 and by == 0.0):
            for k in range(SECTORS):  # along a ray, or through Z: every sector
                radii[k] = min(radii[k], nearest)
            continue
        low, high = _sector(ax, ay), _sector(bx, by)
        if cross < 0.0:  # clockwise from a to b: counter-clockwise from b to a
            low, high = high, low
        for k in range(-1, (high - low) % SECTORS + 2):
            radii[(low + k) % SECTORS] = min(radii[(low + k) % SECTORS], nearest)
    for k in range(SECTORS):
        if radii[k] == np.inf:
            radii[k] = to_ring
    return radii


@numba.njit(cache=True, nogil=True)
def _slide(x, y, h, sx, sy, first, side, polygon, radii, winds, limit):  # pragma: no cover - compiled
    """The largest outside distance of the side's points (mask ``side``) projected with slant
    (sx, sy), or, as soon as one reaches ``limit``, a value >= limit. Round Z (``winds``) a
    point p with |p| - radii[sector(p)] <= best cannot beat best (:func:`_sector_radii`), so
    only the others are tested; the points ``first`` (indices: the farthest and highest) go
    first, so that best grows early."""
    best = 0.0
    for sweep in range(2):
        count = first.shape[0] if sweep == 0 else x.shape[0]
        for j in range(count):
            i = first[j] if sweep == 0 else j
            if sweep == 1 and not side[i]:
                continue
            px, py = x[i] - sx * h[i], y[i] - sy * h[i]
            if winds:
                r = np.sqrt(px * px + py * py)
                if r == 0.0 or r - radii[_sector(px, py)] <= best:
                    continue
            distance = _beyond(px, py, polygon, best)
            if distance > best:
                best = distance
                if best >= limit:
                    return best
    return best


@numba.njit(cache=True, nogil=True)
def _top(values, side, count):  # pragma: no cover - compiled
    """Indices of about the ``count`` largest of values[side] (at least count, unless fewer;
    16 bins between the smallest and the largest, the upper bins kept until count is reached)."""
    low, high, n = np.inf, -np.inf, 0
    for i in range(values.shape[0]):
        if side[i]:
            low, high, n = min(low, values[i]), max(high, values[i]), n + 1
    bins = np.zeros(16, dtype=np.int64)
    width = (high - low) / 16.0
    for i in range(values.shape[0]):
        if side[i]:
            b = 15 if width <= 0.0 else min(15, int((values[i] - low) / width))
            bins[b] += 1
    cut, total = 15, bins[15]
    while total < count and cut > 0:
        cut -= 1
        total += bins[cut]
    threshold = low + cut * width if width > 0.0 else low
    out = np.empty(total, dtype=np.int64)
    k = 0
    for i in range(values.shape[0]):
        if side[i] and values[i] >= threshold and k < total:
            out[k] = i
            k += 1
    return out[:k]


@numba.njit(cache=True, nogil=True)
def _side_margin(x, y, h, rho, side, polygon, to_ring, winds, slants, value, floor):  # pragma: no cover
    """Compiled body of :func:`side_margin`; side: (k,) bool mask."""
    k = slants.shape[0]
    reach = 0.0
    for j in range(polygon.shape[0]):
        reach = max(reach, np.sqrt(polygon[j, 0] * polygon[j, 0] + polygon[j, 1] * polygon[j, 1]))
    height = np.abs(h)
    lipschitz = 0.0
    for i in range(x.shape[0]):
        if side[i]:
            lipschitz = max(lipschitz, height[i])
    few = np.concatenate((_top(rho, side, SLIP_BOUND_POINTS), _top(height, side, SLIP_BOUND_POINTS)))
    radii = _sector_radii(polygon, to_ring) if winds else np.zeros(SECTORS)
    # a projected point beyond the polygon's reach is outside by at least the difference
    lower = np.empty(k)
    for d in range(k):
        far = 0.0  # squared (sqrt is monotone and correctly rounded: the same maximum)
        for i in few:
            px, py = x[i] - slants[d, 0] * h[i], y[i] - slants[d, 1] * h[i]
            far = max(far, px * px + py * py)
        lower[d] = np.sqrt(far) - reach
    todo = np.ones(k, dtype=np.bool_)
    while True:
        d, low = -1, np.inf
        for j in range(k):
            if todo[j] and lower[j] < low:
                d, low = j, lower[j]
        if d < 0 or low >= value:
            return value  # every slide left is outside by at least value
        todo[d] = False
        found = _slide(x, y, h, slants[d, 0], slants[d, 1], few, side, polygon, radii, winds, value)
        value = min(value, found)
        if value < floor:
            return value
        # a point's projection moves by |h| |slant - slant'|, and the distance outside a
        # polygon is 1-Lipschitz: what this slide found bounds the others from below
        for j in range(k):
            if todo[j]:
                gap = np.sqrt((slants[j, 0] - slants[d, 0]) ** 2 + (slants[j, 1] - slants[d, 1]) ** 2)
                lower[j] = max(lower[j], found - lipschitz * gap)


@numba.njit(cache=True, nogil=True)
def _gather(vertices, centre, e1, e2, axis, side, count):  # pragma: no cover - compiled
    """x, y (in Pi's frame e1, e2 about Z), h (height over Pi along A) and rho = |(x, y)| of
    the ``count`` vertices in the mask ``side`` (n,), in index order: vertices (n, 3);
    centre, e1, e2, axis (3,) -> four (count,) arrays."""
    x, y, h, rho = np.empty(count), np.empty(count), np.empty(count), np.empty(count)
    x0 = centre[0] * e1[0] + centre[1] * e1[1] + centre[2] * e1[2]
    y0 = centre[0] * e2[0] + centre[1] * e2[1] + centre[2] * e2[2]
    h0 = centre[0] * axis[0] + centre[1] * axis[1] + centre[2] * axis[2]
    k = 0
    for i in range(side.shape[0]):
        if side[i]:
            a, b, c = vertices[i, 0], vertices[i, 1], vertices[i, 2]
            x[k] = a * e1[0] + b * e1[1] + c * e1[2] - x0
            y[k] = a * e2[0] + b * e2[1] + c * e2[2] - y0
            h[k] = a * axis[0] + b * axis[1] + c * axis[2] - h0
            rho[k] = np.sqrt(x[k] * x[k] + y[k] * y[k])
            k += 1
    return x, y, h, rho


@numba.njit(cache=True, nogil=True)
def farthest(vertices, centres, e1, e2, side_a, side_b):  # pragma: no cover - compiled
    """(k, 2): for each of k rings, the largest rho (as :func:`_gather` computes it) over
    the vertices of each side, -inf for an empty side. vertices (n, 3); centres,
    e1, e2 (k, 3); side_a, side_b (k, n) bool. Nothing of size (k, n) is made."""
    k, n = side_a.shape
    out = np.full((k, 2), -np.inf)
    for r in range(k):
        x0 = centres[r, 0] * e1[r, 0] + centres[r, 1] * e1[r, 1] + centres[r, 2] * e1[r, 2]
        y0 = centres[r, 0] * e2[r, 0] + centres[r, 1] * e2[r, 1] + centres[r, 2] * e2[r, 2]
        far_a, far_b = -1.0, -1.0  # squared: sqrt is monotone and correctly rounded, so the same maximum
        for i in range(n):
            if side_a[r, i] or side_b[r, i]:
                a, b, c = vertices[i, 0], vertices[i, 1], vertices[i, 2]
                x = a * e1[r, 0] + b * e1[r, 1] + c * e1[r, 2] - x0
                y = a * e2[r, 0] + b * e2[r, 1] + c * e2[r, 2] - y0
                if side_a[r, i]:
                    far_a = max(far_a, x * x + y * y)
                else:
                    far_b = max(far_b, x * x + y * y)
        if far_a >= 0.0:
            out[r, 0] = np.sqrt(far_a)
        if far_b >= 0.0:
            out[r, 1] = np.sqrt(far_b)
    return out


@numba.njit(cache=True, nogil=True)
def ring_sides(parent, order, ptr, children, labels, ring_labels, vertices, centres, e1, e2):  # pragma: no cover
    """Both sides of k rings, with :func:`farthest`'s reach and their sizes, in one pass per
    ring and without a (k, n_total) array of flips: a vertex's side is the parity of the
    ring's crossings on its spanning-tree path from the root (:class:`geocage.scores.ranking.CutParity`).

    parent (N,) and order (t,) the tree (N >= n: the capped mesh's vertices too; order has
    the non-root vertices, parents first); ring r crosses the tree edges above the vertices
    children[ptr[r]:ptr[r + 1]]; labels (n,) the vertices' components and ring_labels (k,)
    each ring's (a side keeps its ring's component only); vertices (n, 3); centres, e1, e2
    (k, 3). Returns side_a (odd parity), side_b (k, n) bool, far (k, 2) as :func:`farthest`
    and counts (k, 2) int64."""
    k, n = ptr.shape[0] - 1, labels.shape[0]
    side_a, side_b = np.zeros((k, n), dtype=np.bool_), np.zeros((k, n), dtype=np.bool_)
    far, counts = np.full((k, 2), -np.inf), np.zeros((k, 2), dtype=np.int64)
    flip, parity = np.zeros(parent.shape[0], dtype=np.bool_), np.zeros(parent.shape[0], dtype=np.bool_)
    for r in range(k):
        for j in range(ptr[r], ptr[r + 1]):
            flip[children[j]] = True
        for v in order:
            parity[v] = parity[parent[v]] ^ flip[v]
        for j in range(ptr[r], ptr[r + 1]):
            flip[children[j]] = False
        x0 = centres[r, 0] * e1[r, 0] + centres[r, 1] * e1[r, 1] + centres[r, 2] * e1[r, 2]
        y0 = centres[r, 0] * e2[r, 0] + centres[r, 1] * e2[r, 1] + centres[r, 2] * e2[r, 2]
        far_a, far_b, count_a, count_b = -1.0, -1.0, 0, 0  # squared, as in farthest
        for i in range(n):
            if labels[i] != ring_labels[r]:
                continue
            a, b, c = vertices[i, 0], vertices[i, 1], vertices[i, 2]
            x = a * e1[r, 0] + b * e1[r, 1] + c * e1[r, 2] - x0
            y = a * e2[r, 0] + b * e2[r, 1] + c * e2[r, 2] - y0
            if parity[i]:
                side_a[r, i] = True
                count_a += 1
                far_a = max(far_a, x * x + y * y)
            else:
                side_b[r, i] = True
                count_b += 1
                far_b = max(far_b, x * x + y * y)
        if far_a >= 0.0:
            far[r, 0] = np.sqrt(far_a)
        if far_b >= 0.0:
            far[r, 1] = np.sqrt(far_b)
        counts[r, 0], counts[r, 1] = count_a, count_b
    return side_a, side_b, far, counts


@numba.njit(cache=True, nogil=True)
def distance_from_origin(ptr, rings, plane_xy):  # pragma: no cover - compiled
    """(k,) the distance from Z (the origin of Pi) to each ring's polygon: ring r is
    plane_xy[ptr[rings[r]]:ptr[rings[r] + 1]] (a polyline (m + 1, 2); closed rings repeat
    their first point last); inf for a ring of fewer than two points."""
    out = np.full(rings.shape[0], np.inf)
    for r in range(rings.shape[0]):
        start, stop = ptr[rings[r]], ptr[rings[r] + 1]
        nearest = np.inf
        for j in range(start, stop - 1):
            ax, ay = plane_xy[j, 0], plane_xy[j, 1]
            abx, aby = plane_xy[j + 1, 0] - ax, plane_xy[j + 1, 1] - ay
            t = min(max(-(ax * abx + ay * aby) / max(abx * abx + aby * aby, 1e-300), 0.0), 1.0)
            px, py = ax + t * abx, ay + t * aby
            nearest = min(nearest, np.sqrt(px * px + py * py))
        out[r] = nearest
    return out


@numba.njit(cache=True, nogil=True)
def ring_margin(vertices, centre, e1, e2, axis, side_a, side_b, count_a, count_b, polygon, to_ring, winds, slants,
                floor):  # pragma: no cover - compiled
    """The slip margin of a ring: the smaller over its two sides of :func:`side_margin`, the
    side with fewer vertices first (most often the easier way out); inf when a side is
    empty (the ring does not separate); a value below ``floor`` as soon as one is found.

    The ring lies in the plane through ``centre`` with frame e1, e2 and normal ``axis`` (3,)
    each; its sides are the masks side_a, side_b (n,) of vertices (n, 3), with count_a and
    count_b vertices. Each side's plane coordinates are gathered here, for its own
    vertices only and only when that side is reached, and not kept."""
    if count_a == 0 or count_b == 0:
        return np.inf
    value = np.inf
    if count_a <= count_b:
        order = ((side_a, count_a), (side_b, count_b))
    else:
        order = ((side_b, count_b), (side_a, count_a))
    for side, count in order:
        x, y, h, rho = _gather(vertices, centre, e1, e2, axis, side, count)
        value = _side_margin(x, y, h, rho, np.ones(count, dtype=np.bool_), polygon, to_ring, winds, slants,
                             value, floor)
        if value < floor:
            return value
    return value


def side_margin(x: np.ndarray, y: np.ndarray, h: np.ndarray, rho: np.ndarray, polygon: np.ndarray, to_ring: float,
                slants: np.ndarray, value: float = np.inf, floor: float = -np.inf, winds: bool = True,
                side: np.ndarray | None = None) -> float:
    """min(value, the side's margin), or a value below ``floor`` as soon as one is found (then
    not necessarily the smallest).

    x, y, h, rho (k,) float64: vertices (module doc), of which the side is the (k,) bool
    mask ``side`` (all if None); polygon (m + 1, 2) closed; to_ring: the polygon's distance
    from Z; slants (s, 2) (:func:`slide_slants`); winds: the polygon winds round Z (only then
    does |p| - the polygon's nearest radius in p's sector bound a point's distance).
    Slides go best-first by a lower bound of their value and are skipped once the bound
    reaches the value found: the farthest projection of a few points (about the
    SLIP_BOUND_POINTS farthest from Z and as many highest over Pi) beyond the polygon's
    reach, and what an evaluated slide found minus the side's largest |h| times the distance
    between the two slants. Equal to ``min(value, outside_distances(...).min())`` bit for
    bit when it returns no value below ``floor`` (tested).
    """
    x, y, h, rho = (np.ascontiguousarray(a, dtype=np.float64) for a in (x, y, h, rho))
    side = np.ones(len(x), dtype=bool) if side is None else np.ascontiguousarray(side, dtype=bool)
    if not side.any():
        return float(value)
    return float(_side_margin(x, y, h, rho, side, np.ascontiguousarray(polygon, dtype=np.float64), float(to_ring),
                              bool(winds), np.ascontiguousarray(slants, dtype=np.float64), float(value), float(floor)))
