"""synthesize: place the manipulator on the original object at the best ball (Algorithm 1,
paper IV-D): the net of points (geocage.grasp.net) or an articulated hand
(geocage.grasp.synthesis); writes ``grasp.json``.
"""

from __future__ import annotations

import numpy as np

from geocage.grasp.net import NET, net_of_points, path_band
from geocage.mesh.surface import closest_surface_points


# --------------------------------------------------------------------------- runner
LIBRARIES = ("numpy", "scipy", "open3d", "pybullet")


def run(ctx) -> dict:
    import json
    import math

    from geocage.reporting import recording
    from geocage.mesh.io import read_ply
    from geocage.mesh.parts import load_parts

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
        from geocage.grasp.synthesis import synthesize_hand_grasp

        options = dict(params["hand"])
        options["approach_mode"], options["autoclose_mode"] = options.pop("approach"), options.pop("autoclose")
        from geocage.sim import tracing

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
    return {**summary, "centre_vertex": centre_vertex, "metres_per_unit": metres_per_unit}
