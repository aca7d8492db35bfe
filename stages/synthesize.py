"""Synthesize: place the hand on the original object (paper IV-D), net of points.

Core functions only; no file I/O. Everything is in object units (the original mesh
normalised to bounding radius 1); the caller converts sizes given in mean edge
lengths into lengths before calling.

The net of points imitates a deformable hand that makes contact over the whole
geodesic ball: "We created a small sphere for every vertex inside G_r(p) and moved it
along the normal direction by a fixed offset away from the object. Then, we gradually
shifted all spheres back towards the object along the normal direction until a small
threshold distance is achieved." The ball's vertices come from the *noisy* mesh, so
each is first carried to the nearest point of the *original* mesh, whose normal
(the angle-weighted pseudo-normal of the face, edge or vertex it lies on) gives the
direction.

Surface queries use open3d's RaycastingScene (trimesh's proximity needs rtree, which
the project does not install) to find the nearest triangle, then recompute the point
on that triangle in float64.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def _check_mesh(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.asarray(vertices)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"object_vertices must be (n, 3) float, got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer):
        raise ValueError(f"object_faces must be (m, 3) int, got {faces.shape} {faces.dtype}")
    if len(faces) == 0 or faces.min() < 0 or faces.max() >= len(vertices):
        raise ValueError(f"object_faces must index the {len(vertices)} vertices")
    return vertices.astype(np.float64), faces.astype(np.int64)


def _check_points(points, name="points") -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"{name} must be (n, 3) float, got {points.shape}")
    return points


def closest_point_on_triangles(points: np.ndarray, a: np.ndarray, b: np.ndarray,
                               c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of triangle (a_i, b_i, c_i) to points_i, vectorised (Ericson 5.1.5).

    points, a, b, c : (n, 3) float -> closest (n, 3) float, barycentric (n, 3) float
    (weights of a, b, c).
    """
    ab, ac, ap = b - a, c - a, points - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = points - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = points - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2

    with np.errstate(divide="ignore", invalid="ignore"):
        # interior (default)
        denom = va + vb + vc
        v = vb / denom
        w = vc / denom
        u = 1.0 - v - w
        bary = np.stack([u, v, w], axis=1)

        def assign(mask, values):
            bary[mask] = values[mask] if values.ndim == 2 else values

        # Ericson's regions are tested in the order A, B, AB, C, AC, BC, interior; the
        # first that matches wins, so they are written here in reverse (last write wins)
        mask = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)  # edge BC
        wbc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        assign(mask, np.stack([np.zeros_like(wbc), 1 - wbc, wbc], axis=1))
        mask = (vb <= 0) & (d2 >= 0) & (d6 <= 0)  # edge AC
        wac = d2 / (d2 - d6)
        assign(mask, np.stack([1 - wac, np.zeros_like(wac), wac], axis=1))
        assign((d6 >= 0) & (d5 <= d6), np.array([0.0, 0.0, 1.0]))  # vertex C
        mask = (vc <= 0) & (d1 >= 0) & (d3 <= 0)  # edge AB
        vab = d1 / (d1 - d3)
        assign(mask, np.stack([1 - vab, vab, np.zeros_like(vab)], axis=1))
        assign((d3 >= 0) & (d4 <= d3), np.array([0.0, 1.0, 0.0]))  # vertex B
        assign((d1 <= 0) & (d2 <= 0), np.array([1.0, 0.0, 0.0]))  # vertex A
    bary = np.nan_to_num(bary, nan=1.0 / 3.0)  # degenerate triangles
    closest = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c
    return closest, bary


class SurfaceQuery:
    """Nearest points, normals and signed distances on one closed mesh.

    A class because building the acceleration structure is the costly part; the
    queries are vectorised over points.

    The normal at a nearest point is the angle-weighted pseudo-normal of the feature
    it lies on (Baerentzen & Aanaes 2005): the face normal inside a triangle, the mean
    of the two face normals on an edge, the angle-weighted vertex normal at a vertex.
    Unlike interpolated vertex normals it is right on large flat faces (CSG meshes
    have long thin triangles across their caps).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
        A closed, consistently oriented mesh (inside / outside is decided by ray
        parity, the normals are flipped if the mesh is oriented inwards).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self._init_scene(*_check_mesh(vertices, faces))

    def _init_scene(self, vertices: np.ndarray, faces: np.ndarray, normals: bool = True) -> None:
        import open3d as o3d
        import trimesh

        self.vertices, self.faces = vertices, faces
        self.face_normals = None
        if normals:
            mesh = trimesh.Trimesh(self.vertices, self.faces, process=False)
            sign = -1.0 if mesh.volume < 0 else 1.0
            self.face_normals = sign * np.asarray(mesh.face_normals, dtype=np.float64)
            self.vertex_normals = sign * np.asarray(mesh.vertex_normals, dtype=np.float64)
            # one row per (face, edge k) with edge k opposite corner k: BC, CA, AB
            unique = np.asarray(mesh.faces_unique_edges)  # columns: edges 01, 12, 20
            self._face_edges = unique[:, [1, 2, 0]]
            edge_sum = np.zeros((len(mesh.edges_unique), 3))
            np.add.at(edge_sum, unique.ravel(), np.repeat(self.face_normals, 3, axis=0))
            self._edge_normals = edge_sum / np.maximum(
                np.linalg.norm(edge_sum, axis=1, keepdims=True), 1e-300)
        self._o3c = o3d.core
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(o3d.core.Tensor(self.vertices.astype(np.float32)),
                                  o3d.core.Tensor(self.faces.astype(np.uint32)))

    def _pseudo_normals(self, face_ids: np.ndarray, bary: np.ndarray) -> np.ndarray:
        normals = self.face_normals[face_ids].copy()
        zero = bary <= 1e-12
        count = zero.sum(axis=1)
        on_edge = np.flatnonzero(count == 1)
        if len(on_edge):
            corner = np.argmax(zero[on_edge], axis=1)  # the edge opposite this corner
            normals[on_edge] = self._edge_normals[self._face_edges[face_ids[on_edge], corner]]
        at_vertex = np.flatnonzero(count == 2)
        if len(at_vertex):
            corner = np.argmax(~zero[at_vertex], axis=1)
            normals[at_vertex] = self.vertex_normals[self.faces[face_ids[at_vertex], corner]]
        return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)

    def _tensor(self, points: np.ndarray):
        return self._o3c.Tensor(np.ascontiguousarray(points, dtype=np.float32))

    def closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest surface point, its outward unit (pseudo-)normal and the distance.

        points : (n, 3) float -> closest (n, 3), normals (n, 3), distances (n,)
        """
        points = _check_points(points)
        if len(points) == 0:
            return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
        answer = self._scene.compute_closest_points(self._tensor(points), nthreads=1)
        face_ids = answer["primitive_ids"].numpy().astype(np.int64)
        triangles = self.faces[face_ids]
        a, b, c = (self.vertices[triangles[:, k]] for k in range(3))
        closest, bary = closest_point_on_triangles(points, a, b, c)
        distance = np.linalg.norm(points - closest, axis=1)
        if self.face_normals is None:
            return closest, None, distance
        return closest, self._pseudo_normals(face_ids, bary), distance

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance to the surface, negative inside. points : (n, 3) -> (n,)"""
        points = _check_points(points)
        if len(points) == 0:
            return np.zeros(0)
        _, _, distance = self.closest(points)
        inside = self._scene.compute_occupancy(self._tensor(points), nthreads=1).numpy() > 0.5
        return np.where(inside, -distance, distance)


class ConvexUnionQuery:
    """Signed distance to a union of convex parts (negative inside any part).

    Outside every part, the distance to the union is the distance to the nearest
    part surface (open3d over all hull triangles, float64 on the nearest triangle);
    inside is decided exactly by each hull's face planes.

    Parameters
    ----------
    parts : list of ((k, 3) float, (f, 3) int)
        Convex parts (faces ignored: each part's convex hull is used).
    """

    def __init__(self, parts):
        from scipy.spatial import ConvexHull

        vertices, faces, planes, first = [], [], [], 0
        for part_vertices, _ in parts:
            hull = ConvexHull(np.asarray(part_vertices, dtype=np.float64))
            vertices.append(hull.points)
            faces.append(hull.simplices + first)
            planes.append((hull.points.min(axis=0), hull.points.max(axis=0), hull.equations))
            first += len(hull.points)
        if not vertices:
            raise ValueError("parts must hold at least one convex part, got none")
        self._surface = SurfaceQuery.__new__(SurfaceQuery)
        self._surface._init_scene(np.concatenate(vertices), np.concatenate(faces), normals=False)
        self._planes = planes

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """points : (n, 3) float -> (n,) float, negative inside a part."""
        points = _check_points(points)
        _, _, distance = self._surface.closest(points)
        inside = np.zeros(len(points), dtype=bool)
        for low, high, equations in self._planes:
            candidates = np.flatnonzero(np.all((points >= low) & (points <= high), axis=1))
            if len(candidates):
                local = points[candidates]
                inside[candidates[(local @ equations[:, :3].T + equations[:, 3]).max(axis=1) < 0]] = True
        return np.where(inside, -distance, distance)


_QUERIES: dict[str, SurfaceQuery] = {}


def surface_query(vertices: np.ndarray, faces: np.ndarray) -> SurfaceQuery:
    """A :class:`SurfaceQuery` of the mesh, kept for the next call with the same mesh (a
    worker places every hand of an object on the same original mesh; queries do not
    change it). At most 8 meshes are kept."""
    from geocage.cache import array_digest

    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    key = array_digest(vertices, faces)
    if key not in _QUERIES:
        if len(_QUERIES) >= 8:
            _QUERIES.pop(next(iter(_QUERIES)))
        _QUERIES[key] = SurfaceQuery(vertices, faces)
    return _QUERIES[key]


def closest_surface_points(object_vertices: np.ndarray, object_faces: np.ndarray,
                           points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One-shot :meth:`SurfaceQuery.closest`: nearest points (n, 3), outward unit
    normals (n, 3) and distances (n,) of ``points`` (n, 3) on the mesh."""
    return surface_query(object_vertices, object_faces).closest(points)


def net_of_points(object_vertices: np.ndarray, object_faces: np.ndarray, points: np.ndarray, *,
                  sphere_radius: float, offset: float, clearance: float,
                  step: float | None = None, max_outward: float | None = None,
                  refine_iterations: int = 12, parts=None,
                  return_index: bool = False):
    """Spheres of a net of points over the given surface points (paper IV-D).

    For each point: take the nearest point q of the original mesh and its outward
    normal n; put the sphere's centre at q + (sphere_radius + offset) n, i.e. its surface
    ``offset`` away from q; move it back along -n in steps of ``step`` while its
    clearance (signed distance from the sphere's surface to the object's surface,
    measured to the whole mesh, not only to q) stays at least ``clearance``; refine
    the last step by bisection. A sphere that already starts closer than ``clearance``
    (a concave spot where other parts of the object are near) is moved outwards in
    steps instead, up to ``max_outward`` beyond the offset, and dropped if it still
    cannot be placed.

    Parameters
    ----------
    object_vertices : (n, 3) float ; object_faces : (m, 3) int
        The original (closed) mesh, object units.
    points : (k, 3) float
        Surface points, e.g. the vertices of the best geodesic ball on the noisy mesh.
    sphere_radius : float
        Radius of every sphere, object units.
    offset : float
        Starting gap between a sphere's surface and the surface point, object units.
    clearance : float
        Target gap between the spheres' surfaces and the object, object units
        (0 <= clearance <= offset).
    step : float, optional
        Back-off step, object units; default offset / 50.
    max_outward : float, optional
        How far beyond ``offset`` a sphere may be pushed out; default ``offset``.
    refine_iterations : int
        Bisection iterations after the stepping (the final clearance is within
        step / 2**refine_iterations above the target).
    parts : list of ((k, 3) float, (f, 3) int), optional
        The object's convex parts (what the simulation collides with). If given, the
        clearance is measured to the mesh *and* to the parts, whichever is closer:
        the parts bridge concavities (by up to ``decomposition_stats``'
        ``max_excess``) and a sphere placed against the mesh alone can start inside
        them. The direction still comes from the mesh's normal.
    return_index : bool
        Also return the indices (into ``points``) of the spheres kept.

    Returns
    -------
    centres : (j, 3) float
        Sphere centres, object units (j <= k; dropped spheres are left out).
    radii : (j,) float
        Sphere radii.
    index : (j,) int
        Only with ``return_index``.
    """
    points = _check_points(points)
    if sphere_radius <= 0:
        raise ValueError(f"sphere_radius must be > 0, got {sphere_radius}")
    if not 0 <= clearance <= offset:
        raise ValueError(f"need 0 <= clearance <= offset, got clearance {clearance}, offset {offset}")
    step = offset / 50.0 if step is None else float(step)
    max_outward = offset if max_outward is None else float(max_outward)
    if step <= 0:
        raise ValueError(f"step must be > 0, got {step}")

    surface = surface_query(object_vertices, object_faces)
    hulls = ConvexUnionQuery(parts) if parts is not None else None
    base, normals, _ = surface.closest(points)

    def gap(indices: np.ndarray, t: np.ndarray) -> np.ndarray:
        centres = base[indices] + (sphere_radius + t)[:, None] * normals[indices]
        distance = surface.signed_distance(centres)
        if hulls is not None:
            distance = np.minimum(distance, hulls.signed_distance(centres))
        return distance - sphere_radius

    n = len(points)
    t = np.full(n, float(offset))
    everyone = np.arange(n)
    current = gap(everyone, t)

    # too close from the start: push outwards
    pushed = 0.0
    close = everyone[current < clearance]
    while len(close) and pushed < max_outward - 1e-12:
        pushed = min(pushed + step, max_outward)
        t[close] = offset + pushed
        current[close] = gap(close, t[close])
        close = close[current[close] < clearance]
    kept = np.ones(n, dtype=bool)
    kept[close] = False

    # back off in steps; `low` is the first position that is too close
    low = np.full(n, -np.inf)
    active = everyone[kept]
    while len(active):
        trial = t[active] - step
        ok = trial >= 0.0
        trial = np.maximum(trial, 0.0)
        trial_gap = gap(active, trial)
        good = ok & (trial_gap >= clearance)
        t[active[good]] = trial[good]
        current[active[good]] = trial_gap[good]
        stopped = active[~good]
        low[stopped] = trial[~good]
        active = active[good]

    # bisection between low (too close) and t (far enough)
    refine = everyone[kept & np.isfinite(low) & (low < t)]
    for _ in range(refine_iterations):
        if not len(refine):
            break
        middle = 0.5 * (low[refine] + t[refine])
        middle_gap = gap(refine, middle)
        good = middle_gap >= clearance
        t[refine[good]] = middle[good]
        low[refine[~good]] = middle[~good]

    index = everyone[kept]
    centres = base[index] + (sphere_radius + t[index])[:, None] * normals[index]
    radii = np.full(len(index), float(sphere_radius))
    if return_index:
        return centres, radii, index
    return centres, radii


def hand_base_pose(point: np.ndarray, normal: np.ndarray, axis: np.ndarray | None = None, *,
                   distance: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A hand-base frame over a surface point: z along the outward normal.

    Parameters
    ----------
    point : (3,) float
        Grasp centre on the surface.
    normal : (3,) float
        Outward surface normal there (need not be unit).
    axis : (3,) float, optional
        Direction for the frame's x axis (e.g. along the stretched fingers, chosen
        orthogonal to the ball's main axis for circle cages); projected onto the plane
        orthogonal to the normal. Default: the world axis least aligned with the
        normal, projected likewise (deterministic).
    distance : float
        Place the base this far from ``point`` along the normal.

    Returns
    -------
    position : (3,) float
    quaternion : (4,) float, xyzw
    """
    point = np.asarray(point, dtype=np.float64).reshape(3)
    z = np.asarray(normal, dtype=np.float64).reshape(3)
    if np.linalg.norm(z) == 0:
        raise ValueError("normal must be non-zero")
    z = z / np.linalg.norm(z)
    if axis is None:
        axis = np.eye(3)[np.argmin(np.abs(z))]
    x = np.asarray(axis, dtype=np.float64).reshape(3)
    x = x - np.dot(x, z) * z
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("axis must not be parallel to the normal")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    rotation = Rotation.from_matrix(np.column_stack([x, y, z]))
    return point + distance * z, rotation.as_quat()


# --------------------------------------------------------------------------- runner
SOURCES = ("geocage/meshio.py", "geocage/recording.py", "geocage/viewer.py", "geocage/shake.py", "geocage/tracing.py",
           "geocage/physics.py", "geocage/parts.py",
           "geocage/hands.py", "geocage/urdf_hands.py", "geocage/grasping.py", "geocage/closing.py", "data/hands/hexapus.yaml", "data/hands/two_finger.yaml",
           "data/hands/schunk_sdh.yaml", "data/hands/anthropomorphic.yaml")
LIBRARIES = ("numpy", "scipy", "open3d", "pybullet")
NET = "net"


def path_band(vertices: np.ndarray, ball: np.ndarray, path: np.ndarray, width: float) -> np.ndarray:
    """Indices of the ball's vertices within ``width`` of a vertex of the path, (k,) int.

    vertices : (n, 3) float ; ball, path : vertex indices. This is the paper's "vertices
    on the mesh close to the path P_r(p)" for a circle-caging net."""
    from scipy.spatial import cKDTree

    if len(path) == 0:
        return np.zeros(0, dtype=np.int64)
    distance, _ = cKDTree(vertices[path]).query(vertices[ball], k=1)
    return np.sort(ball[distance <= width])


def run(ctx) -> dict:
    import json
    import math

    from geocage import recording
    from geocage.meshio import read_ply
    from geocage.parts import load_parts

    label, params = ctx.label, ctx.params
    cage, hand = label["cage"], label["hand"]
    noisy_v, noisy_f = read_ply(ctx.inputs["mesh"] / "mesh.ply")
    original_v, original_f = read_ply(ctx.inputs["original"] / "mesh.ply")
    parts = load_parts(ctx.inputs["parts"] / "parts.npz")
    scores_meta = json.loads((ctx.inputs["scores"] / "meta.json").read_text())["summary"]
    edge = scores_meta["mean_edge_length"]
    with np.load(ctx.inputs["scores"] / "scores.npz", allow_pickle=False) as data:
        ranking = data["sphere_ranking" if cage == "S2" else "circle_ranking"]
        ball = data["sphere_ball" if cage == "S2" else "circle_ball"]
        axis = data["sphere_axis" if cage == "S2" else "circle_axis"]
        line_centre = data["sphere_centre" if cage == "S2" else "circle_ring_centre"]
        path = data["circle_path"] if cage == "S1" else np.zeros(0, dtype=np.int64)
    centre_vertex = int(ranking[0])
    points, normals, _ = closest_surface_points(original_v, original_f, noisy_v[[centre_vertex]])
    metres_per_unit = label["scale"] * params["finger_length"] / math.pi
    grasp = {"object": label["object"], "scale": label["scale"], "sample": label["sample"], "hand": hand,
             "cage": cage, "centre_vertex": centre_vertex, "point": points[0].tolist(),
             "normal": normals[0].tolist(), "axis": np.asarray(axis, dtype=float).tolist(),
             "line_centre": np.asarray(line_centre, dtype=float).tolist(),
             "metres_per_unit": metres_per_unit, "finger_length": params["finger_length"],
             "mean_edge_length": edge}
    if hand == NET:
        support = ball if cage == "S2" else path_band(noisy_v, ball, path, params["net_path_band"] * edge)
        centres, radii = net_of_points(
            original_v, original_f, noisy_v[support], sphere_radius=params["net_sphere_radius"] * edge,
            offset=params["net_offset"] * edge, clearance=params["net_clearance"] * edge, parts=parts)
        # a net none of whose spheres lies outside the object is no hand at all: the grasp is
        # kept (empty), verify drops the object and certify lets it go, so it counts as a failure
        placed = len(centres) > 0
        if not placed:
            ctx.warn(f"no sphere of the {cage} net could be placed outside the object: an empty hand, "
                     f"counted as a failed grasp")
        grasp.update({"base_position": (np.mean(centres, axis=0) if placed else points[0]).tolist(),
                      "base_orientation": [0, 0, 0, 1],
                      "spheres": {"centres": centres.tolist(), "radii": radii.tolist()},
                      "support_vertices": int(len(support)), "placed": bool(placed)})
        summary = {"spheres": int(len(centres)), "support_vertices": int(len(support))}
    else:
        from geocage.grasping import synthesize_hand_grasp

        options = dict(params["hand"])
        options["approach_mode"], options["autoclose_mode"] = options.pop("approach"), options.pop("autoclose")
        from geocage import tracing

        with tracing.trace() as trace:  # every pose approach and autoclose put the hand in, for the recording
            closed = synthesize_hand_grasp(parts, hand, points[0], normals[0], np.asarray(axis), cage,
                                           metres_per_unit, line_centre=np.asarray(line_centre),
                                           finger_length=params["finger_length"], **options)
        grasp.update(closed)
        summary = {k: closed[k] for k in ("min_distance", "all_fingers_closed", "approach_blocked",
                                          "approach_attempts", "palm_distance") if k in closed}
    with open(ctx.out / "grasp.json", "w") as handle:
        json.dump(grasp, handle, indent=1, sort_keys=True)

    base = ctx.entity  # in the object's unit frame, as load/original (logged there, once per object)
    recording.log_points(ctx.rec, f"{base}/ball", noisy_v[ball], radius=0.25 * edge, color=(220, 60, 60))
    if hand == NET:
        ctx.rec.log(f"{base}/net", recording.rr.Points3D(centres.astype(np.float32), radii=radii.astype(np.float32),
                                                         colors=[(60, 90, 220)]))
    else:  # the hand through approach and autoclose, in metres under a transform back to object units
        from geocage import viewer

        closed_hand = viewer.closed_hand_links(grasp)
        phases, poses = trace.states(limit=60)
        closed_pose = np.concatenate([closed_hand["link_position"], closed_hand["link_quaternion"]], axis=2)
        poses = np.concatenate([poses, closed_pose]) if len(phases) else closed_pose
        ctx.rec.log(f"{base}/hand", recording.rr.Transform3D(scale=1.0 / metres_per_unit), static=True)
        viewer.log_hand(ctx.rec, f"{base}/hand", closed_hand["shapes"], closed_hand["link_names"],
                        np.arange(len(poses)), poses[:, :, :3], poses[:, :, 3:], timeline=viewer.SYNTH_TIMELINE)
        ctx.rec.send_columns(f"{base}/phase", indexes=[recording.rr.TimeColumn(viewer.SYNTH_TIMELINE,
                                                                                sequence=np.arange(len(poses)))],
                             columns=recording.rr.TextLog.columns(text=phases + ["closed (as verify loads it)"]))
    return {**summary, "centre_vertex": centre_vertex, "metres_per_unit": metres_per_unit}
