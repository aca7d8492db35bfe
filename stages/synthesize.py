"""synthesize: place the manipulator on the original object at the best ball (Algorithm 1,
paper IV-D), as ``grasp.json``.

A thin runner: it reads both meshes, the convex parts and the scores, carries the best
centre from the noisy mesh to the nearest point of the original (geocage.mesh.surface),
and places the net of points (geocage.grasp.net.place_net) or places and closes an
articulated hand (geocage.grasp.synthesis.synthesize_hand_grasp); it writes the grasp and,
to the recording, the ball and the net or the hand's approach and autoclose ending in the
closed hand as verify loads it (geocage.grasp.closed).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from geocage.grasp.net import NET, place_net
from geocage.mesh.surface import closest_surface_points


class _Inputs(NamedTuple):
    """What synthesize reads: both meshes (object units), the parts and the best ball."""

    noisy_v: np.ndarray  # (n, 3) float
    noisy_f: np.ndarray  # (m, 3) int
    original_v: np.ndarray  # (n', 3) float
    original_f: np.ndarray  # (m', 3) int
    parts: list  # convex parts, ((k, 3) float, (f, 3) int) each
    edge: float  # the noisy mesh's mean edge length, object units
    ranking: np.ndarray  # (r,) int: noisy-mesh vertices, best ball centre first
    ball: np.ndarray  # (b,) int: the best ball's vertices
    axis: np.ndarray  # (3,) float
    line_centre: np.ndarray  # (3,) float
    path: np.ndarray  # (l,) int: the best circle's path (S1), empty for S2


def _read_inputs(ctx, cage: str) -> _Inputs:
    """Read the noisy and original meshes, the parts and the scores of ``cage``'s ball."""
    import json

    from geocage.mesh.io import read_ply
    from geocage.mesh.parts import load_parts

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
    return _Inputs(noisy_v, noisy_f, original_v, original_f, parts, edge, ranking, ball, axis, line_centre, path)


def _hand_grasp(params: dict, inputs: _Inputs, hand: str, cage: str, point: np.ndarray, normal: np.ndarray,
                metres_per_unit: float):
    """An articulated hand placed and closed by geocage.grasp.synthesis.synthesize_hand_grasp
    with ``params["hand"]``'s options: (its grasp fields, the summary, the trace of the poses
    approach and autoclose put the hand in)."""
    from geocage.grasp.synthesis import synthesize_hand_grasp

    options = dict(params["hand"])
    options["approach_mode"], options["autoclose_mode"] = options.pop("approach"), options.pop("autoclose")
    from geocage.sim import tracing

    with tracing.trace() as trace:  # every pose approach and autoclose put the hand in, for the recording
        closed = synthesize_hand_grasp(inputs.parts, hand, point, normal, np.asarray(inputs.axis), cage,
                                       metres_per_unit, line_centre=np.asarray(inputs.line_centre),
                                       finger_length=params["finger_length"], **options)
    summary = {k: closed[k] for k in ("min_distance", "all_fingers_closed", "approach_blocked",
                                      "approach_attempts", "palm_distance") if k in closed}
    return closed, summary, trace


def _record(ctx, inputs: _Inputs, grasp: dict, net, trace, metres_per_unit: float) -> None:
    """Log the ball and the net (``net``, a NetGrasp) or the hand through approach and
    autoclose (``trace``) to the recording."""
    from geocage.reporting import recording

    base = ctx.entity  # in the object's unit frame, as load/original (logged there, once per object)
    recording.log_points(ctx.rec, f"{base}/ball", inputs.noisy_v[inputs.ball], radius=0.25 * inputs.edge,
                         color=(220, 60, 60))
    if net is not None:
        ctx.rec.log(f"{base}/net", recording.rr.Points3D(net.centres.astype(np.float32),
                                                         radii=net.radii.astype(np.float32), colors=[(60, 90, 220)]))
        return
    # the hand through approach and autoclose, in metres under a transform back to object units
    from geocage.grasp.closed import closed_hand_links
    from geocage.reporting import viewer

    closed_hand = closed_hand_links(grasp)
    phases, poses = trace.states(limit=60)
    closed_pose = np.concatenate([closed_hand["link_position"], closed_hand["link_quaternion"]], axis=2)
    poses = np.concatenate([poses, closed_pose]) if len(phases) else closed_pose
    ctx.rec.log(f"{base}/hand", recording.rr.Transform3D(scale=1.0 / metres_per_unit), static=True)
    viewer.log_hand(ctx.rec, f"{base}/hand", closed_hand["shapes"], closed_hand["link_names"],
                    np.arange(len(poses)), poses[:, :, :3], poses[:, :, 3:], timeline=viewer.SYNTH_TIMELINE)
    ctx.rec.send_columns(f"{base}/phase", indexes=[recording.rr.TimeColumn(viewer.SYNTH_TIMELINE,
                                                                            sequence=np.arange(len(poses)))],
                         columns=recording.rr.TextLog.columns(text=phases + ["closed (as verify loads it)"]))


def run(ctx) -> dict:
    import json
    import math

    label, params = ctx.label, ctx.params
    cage, hand = label["cage"], label["hand"]
    inputs = _read_inputs(ctx, cage)
    centre_vertex = int(inputs.ranking[0])
    points, normals, _ = closest_surface_points(inputs.original_v, inputs.original_f,
                                                inputs.noisy_v[[centre_vertex]])
    metres_per_unit = label["scale"] * params["finger_length"] / math.pi
    grasp = {"object": label["object"], "scale": label["scale"], "sample": label["sample"], "hand": hand,
             "cage": cage, "centre_vertex": centre_vertex, "point": points[0].tolist(),
             "normal": normals[0].tolist(), "axis": np.asarray(inputs.axis, dtype=float).tolist(),
             "line_centre": np.asarray(inputs.line_centre, dtype=float).tolist(),
             "metres_per_unit": metres_per_unit, "finger_length": params["finger_length"],
             "mean_edge_length": inputs.edge}
    net = trace = None
    if hand == NET:
        net = place_net(inputs.original_v, inputs.original_f, inputs.noisy_v, inputs.ball, inputs.path, cage,
                        points[0], edge=inputs.edge, sphere_radius=params["net_sphere_radius"],
                        offset=params["net_offset"], clearance=params["net_clearance"],
                        band=params["net_path_band"], parts=inputs.parts)
        # a net none of whose spheres lies outside the object is no hand at all: the grasp is
        # kept (empty), verify drops the object and certify lets it go, so it counts as a failure
        if not net.placed:
            ctx.warn(f"no sphere of the {cage} net could be placed outside the object: an empty hand, "
                     f"counted as a failed grasp")
        grasp.update(net.fields())
        summary = {"spheres": int(len(net.centres)), "support_vertices": int(len(net.support))}
    else:
        closed, summary, trace = _hand_grasp(params, inputs, hand, cage, points[0], normals[0], metres_per_unit)
        grasp.update(closed)
    with open(ctx.out / "grasp.json", "w") as handle:
        json.dump(grasp, handle, indent=1, sort_keys=True)
    _record(ctx, inputs, grasp, net, trace, metres_per_unit)
    return {**summary, "centre_vertex": centre_vertex, "metres_per_unit": metres_per_unit}
