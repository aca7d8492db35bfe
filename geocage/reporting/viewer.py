"""What the recordings show beyond the meshes: the hands, their motion and the plots
under them, and the layout a merged recording opens with.

* :func:`log_hand` draws a hand's links moving through sampled states: one entity per
  kind of shape (``<base>/hand_links/boxes``, ``cylinders``, ``spheres``; a URDF hand's
  convex parts as one mesh per link, ``<base>/hand_links/meshes/<link>``, posed by a
  Transform3D), sizes and colours static, every shape's world centre and orientation per
  state in one column on the ``sim_step`` (verify) or ``synth_step`` (synthesize)
  timeline; :func:`log_hand_static` draws one pose (certify).
* :func:`send_scalars` puts joint angles, the hand-object distance and the contact flag
  on the same timeline (``<base>/plots/...``), so a time-series view shows them under
  the 3D view.

The layout a merged recording opens with is geocage/reporting/blueprint.py's (attached at
publish time, in no stage's code).
"""

from __future__ import annotations

import numpy as np
import rerun as rr

SIM_TIMELINE = "sim_step"  # verify: simulation steps
SYNTH_TIMELINE = "synth_step"  # synthesize: the hand's states through approach and autoclose


def shapes_in_world(shapes: list[dict], link_names: list[str], positions: np.ndarray,
                    quaternions: np.ndarray) -> dict[str, dict]:
    """Every visual shape of the hand in the world, per state.

    shapes : dicts (link, type, size, position, quaternion xyzw, rgba) in link frames;
    positions (S, L, 3), quaternions (S, L, 4): the link frames' world poses at S states.
    Returns per kind ("box", "cylinder", "sphere") ``centers`` (S, n, 3), ``quaternions``
    (S, n, 4) and the constant ``sizes`` (n, 3) (box: full extents; cylinder: length,
    radius, 0; sphere: radius, 0, 0) and ``colors`` (n, 3) uint8."""
    from scipy.spatial.transform import Rotation

    kinds = {"box": "box", "cylinder": "cylinder", "capsule": "cylinder", "sphere": "sphere"}
    out: dict[str, dict] = {}
    for kind in ("box", "cylinder", "sphere"):
        group = [s for s in shapes if kinds.get(s["type"]) == kind]
        if not group:
            continue
        link = np.array([link_names.index(s["link"]) for s in group])
        local_p = np.array([s["position"] for s in group], dtype=np.float64)
        local_q = np.array([s["quaternion"] for s in group], dtype=np.float64)
        states = positions.shape[0]
        frame = Rotation.from_quat(quaternions[:, link].reshape(-1, 4))
        centers = positions[:, link].reshape(-1, 3) + frame.apply(np.tile(local_p, (states, 1)))
        rotations = frame * Rotation.from_quat(np.tile(local_q, (states, 1)))
        sizes = np.zeros((len(group), 3))
        for i, shape in enumerate(group):
            size = shape["size"][:3]
            sizes[i, :len(size)] = size
        out[kind] = {"centers": centers.reshape(states, len(group), 3),
                     "quaternions": rotations.as_quat().reshape(states, len(group), 4), "sizes": sizes,
                     "colors": np.array([[int(255 * c) for c in s["rgba"][:3]] for s in group], dtype=np.uint8)}
    return out


def _entity(base: str, kind: str) -> str:
    return f"{base}/hand_links/" + {"box": "boxes", "cylinder": "cylinders", "sphere": "spheres"}[kind]


def _archetype(kind: str, data: dict, **pose):
    """The archetype drawing ``data``'s shapes (sizes, colours; and ``pose`` if given)."""
    if kind == "box":
        return rr.Boxes3D.from_fields(half_sizes=0.5 * data["sizes"], colors=data["colors"], fill_mode="solid",
                                      **pose)
    if kind == "cylinder":
        return rr.Cylinders3D.from_fields(lengths=data["sizes"][:, 0], radii=data["sizes"][:, 1],
                                          colors=data["colors"], fill_mode="solid", **pose)
    return rr.Ellipsoids3D.from_fields(half_sizes=np.repeat(data["sizes"][:, :1], 3, axis=1), colors=data["colors"],
                                       fill_mode="solid", **pose)


_COLUMNS = {"box": rr.Boxes3D, "cylinder": rr.Cylinders3D, "sphere": rr.Ellipsoids3D}


def link_meshes(shapes: list[dict]) -> dict[str, dict]:
    """The mesh shapes (a URDF hand's convex parts) joined per link, in the link's frame:
    {link: {"vertices" (n, 3), "faces" (m, 3), "colors" (n, 3) uint8}}."""
    from scipy.spatial.transform import Rotation

    out: dict[str, dict] = {}
    for shape in shapes:
        if shape["type"] != "mesh" or "vertices" not in shape:
            continue
        local = Rotation.from_quat(shape["quaternion"]).apply(shape["vertices"]) + np.asarray(shape["position"])
        entry = out.setdefault(shape["link"], {"vertices": [], "faces": [], "colors": [], "count": 0})
        entry["faces"].append(np.asarray(shape["faces"]) + entry["count"])
        entry["vertices"].append(local)
        entry["colors"].append(np.tile([int(255 * c) for c in shape["rgba"][:3]], (len(local), 1)))
        entry["count"] += len(local)
    return {link: {"vertices": np.concatenate(e["vertices"]).astype(np.float32),
                   "faces": np.concatenate(e["faces"]).astype(np.uint32),
                   "colors": np.concatenate(e["colors"]).astype(np.uint8)} for link, e in out.items()}


def _log_meshes(rec: rr.RecordingStream, base: str, shapes: list[dict], link_names: list[str],
                positions: np.ndarray, quaternions: np.ndarray, index) -> None:
    """A URDF hand's meshes: one entity per link (``<base>/hand_links/meshes/<link>``), its
    triangles static in the link frame and the link's pose per state (or static)."""
    for link, mesh in link_meshes(shapes).items():
        entity = f"{base}/hand_links/meshes/{link}"
        rec.log(entity, rr.Mesh3D(vertex_positions=mesh["vertices"], triangle_indices=mesh["faces"],
                                  vertex_colors=mesh["colors"]), static=True)
        column = link_names.index(link)
        if index is None:
            rec.log(entity, rr.Transform3D(translation=positions[0, column], quaternion=quaternions[0, column]),
                    static=True)
        else:
            rec.send_columns(entity, indexes=index, columns=rr.Transform3D.columns(
                translation=positions[:, column].astype(np.float32),
                quaternion=quaternions[:, column].astype(np.float32)))


def log_hand(rec: rr.RecordingStream, base: str, shapes: list[dict], link_names: list[str], steps: np.ndarray,
             positions: np.ndarray, quaternions: np.ndarray, *, timeline: str = SIM_TIMELINE) -> None:
    """The hand's links moving through the states ``steps`` (S,) of ``timeline``: one
    entity per kind of shape (``<base>/hand_links/boxes``, ``cylinders``, ``spheres``),
    sizes and colours static, centres and orientations one column each: a few chunks per
    task, not two per link (a chunk costs about a kilobyte and merging time)."""
    index = [rr.TimeColumn(timeline, sequence=np.asarray(steps, dtype=np.int64))]
    for kind, data in shapes_in_world(shapes, link_names, positions, quaternions).items():
        rec.log(_entity(base, kind), _archetype(kind, data), static=True)
        count = data["sizes"].shape[0]
        rec.send_columns(_entity(base, kind), indexes=index, columns=_COLUMNS[kind].columns(
            centers=data["centers"].reshape(-1, 3).astype(np.float32),
            quaternions=data["quaternions"].reshape(-1, 4).astype(np.float32)).partition([count] * len(steps)))
    _log_meshes(rec, base, shapes, link_names, positions, quaternions, index)


def log_hand_static(rec: rr.RecordingStream, base: str, shapes: list[dict], link_names: list[str],
                    positions: np.ndarray, quaternions: np.ndarray) -> None:
    """One pose of the hand (link frames (L, 3) / (L, 4)), static: a hand as placed."""
    for kind, data in shapes_in_world(shapes, link_names, positions[None], quaternions[None]).items():
        rec.log(_entity(base, kind), _archetype(kind, data, centers=data["centers"][0].astype(np.float32),
                                                quaternions=data["quaternions"][0].astype(np.float32)), static=True)
    _log_meshes(rec, base, shapes, link_names, positions[None], quaternions[None], None)


def send_scalars(rec: rr.RecordingStream, entity: str, steps: np.ndarray, values: np.ndarray,
                 names: list[str] | None = None, *, timeline: str = SIM_TIMELINE) -> None:
    """Scalar series at the states ``steps`` (S,) on ``timeline``: ``values`` (S,) one
    series, or (S, J) J series on one entity (named by ``names``, static)."""
    values = np.asarray(values, dtype=np.float64)
    columns = values.shape[1] if values.ndim == 2 else 1
    if names is not None:
        rec.log(entity, rr.SeriesLines(names=names), static=True)
    rec.send_columns(entity, indexes=[rr.TimeColumn(timeline, sequence=np.asarray(steps, dtype=np.int64))],
                     columns=rr.Scalars.columns(scalars=values.reshape(-1)).partition([columns] * len(values)))
