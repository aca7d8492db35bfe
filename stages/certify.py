"""Certify: could the object leave the fixed, closed hand at all? (escape-path search)

A thin runner over :func:`geocage.sim.escape.certify_grasp` (world, validity, goal, proof
and escape-energy bound are documented there): it loads the grasp and the convex parts
that verify reads, builds the closed hand (:func:`geocage.grasp.closed.hand_from_grasp`),
searches for an escape path, and stores ``certificate.json`` (geocage.sim.records) and the
escape (the object leaving the hand on the ``escape_step`` timeline) in the recording.

``certificate.json`` holds no wall times (they go to meta.json) and its search ends after a
number of state checks, so the same task gives the same bytes on every run; only a search
that the safety cap ``certify.time_limit`` stopped (``timed_out``) depends on the machine.
"""

from __future__ import annotations

import numpy as np

from geocage.sim.records import result_record, write_record

ESCAPE_TIMELINE = "escape_step"
FRAMES_PER_SEGMENT = 12  # recording: states drawn per segment of the escape path


def run(ctx) -> dict:
    import json

    from geocage.grasp.closed import hand_from_grasp
    from geocage.mesh.parts import load_parts
    from geocage.reporting import recording, viewer
    from geocage.sim.escape import certify_grasp, hand_drawing, interpolate_path, object_frames

    grasp = json.loads((ctx.inputs["grasp"] / "grasp.json").read_text())
    parts = load_parts(ctx.inputs["parts"] / "parts.npz")
    mpu = grasp["metres_per_unit"]
    hand = hand_from_grasp(grasp)
    if hand is None:
        # a net that could not be placed (synthesize): nothing holds the object, it escapes by
        # falling, with no lift; stored as a certificate so the row counts as a failure
        record = result_record(ctx.label, ctx.params["seed"], {
            "outcome": "escaped", "found_by": "no hand (the net could not be placed)", "lift": 0.0,
            "lift_fraction": 0.0, "checks": 0, "path": None})
        write_record(ctx.out / "certificate.json", record)
        recording.log_text(ctx.rec, f"{ctx.entity}/result", "outcome: **escaped**: no hand, the net could not "
                           "be placed outside the object")
        return {"outcome": "escaped", "lift": 0.0, "checks": 0, "search_time": 0.0, "energy_time": 0.0}
    options = {k: v for k, v in ctx.params.items() if k != "seed"}
    result = certify_grasp(parts, hand, mpu, ctx.params["seed"], **options)
    timing = {"search_time": result.pop("search_time"), "energy_time": result.pop("energy_time")}
    write_record(ctx.out / "certificate.json", result_record(ctx.label, ctx.params["seed"], result))

    rr = recording.rr
    base = ctx.entity
    ctx.rec.log(base, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)  # metres, gravity along -z
    offsets = np.cumsum([0] + [len(v) for v, _ in parts])[:-1]
    recording.log_mesh(ctx.rec, f"{base}/object/parts", np.concatenate([v for v, _ in parts]) * mpu,
                       np.concatenate([f + o for (_, f), o in zip(parts, offsets)]), color=(170, 170, 190))
    if grasp["hand"] == "net":
        centres, radii = hand
        ctx.rec.log(f"{base}/hand/net", rr.Points3D((centres * mpu).astype(np.float32),
                                                    radii=(radii * mpu).astype(np.float32),
                                                    colors=[(60, 90, 220)]), static=True)
    else:
        drawing = hand_drawing(hand, mpu)
        viewer.log_hand_static(ctx.rec, base, drawing["shapes"], drawing["link_names"], drawing["positions"],
                               drawing["quaternions"])
    inertial = result["object_inertial_frame"]
    if result["path"] is not None:
        centres_path, quaternions = interpolate_path(np.array(result["path"]["positions"]),
                                                     np.array(result["path"]["quaternions"]), FRAMES_PER_SEGMENT)
    else:  # no escape: the object stays where the grasp holds it
        centres_path = np.array([result["start"]["position"]])
        quaternions = np.array([result["start"]["quaternion"]])
    positions, orientations = object_frames(centres_path, quaternions, np.array(inertial["center_of_mass"]),
                                            np.array(inertial["principal_axes"]))
    steps = np.arange(len(positions))
    ctx.rec.send_columns(f"{base}/object", indexes=[rr.TimeColumn(ESCAPE_TIMELINE, sequence=steps)],
                         columns=rr.Transform3D.columns(translation=positions, quaternion=orientations))
    viewer.send_scalars(ctx.rec, f"{base}/plots/rise", steps, centres_path[:, 2] - centres_path[0, 2],
                        timeline=ESCAPE_TIMELINE)
    lift = "none found" if result["lift"] is None else f"{result['lift'] * 1000:.1f} mm ({result['lift_fraction']:.2f} of the object's size)"
    recording.log_text(ctx.rec, f"{base}/result", f"outcome: **{result['outcome']}**, escape-energy bound (lift): "
                       f"{lift}, states checked {result['checks']}, thinnest-link resolution {result['delta'] * 1000:.2f} mm")
    return {"outcome": result["outcome"], "lift": result["lift"], "checks": result["checks"], **timing}
