"""Verify: is the object still caged after random motions of the hand? (paper V-A)

A thin runner over :func:`geocage.sim.shake.verify_grasp` (the set-up, the motions, the
pass / fail rule and when the simulation may stop early are documented there): it
loads the convex parts and the grasp, builds the closed hand
(:func:`geocage.grasp.closed.hand_from_grasp`, with verify's motor parameters), runs the
shake test and stores ``result.json`` (geocage.sim.records) and its recording.
"""

from __future__ import annotations

import numpy as np

from geocage.sim.records import result_record, write_record
from geocage.sim.shake import RECORD_EVERY, verify_grasp


def hand_of(grasp: dict, params: dict):
    """What verify_grasp takes as ``hand`` for a grasp artefact, with verify's motor parameters."""
    from geocage.grasp.closed import hand_from_grasp

    return hand_from_grasp(grasp, motors=params["finger_motors"], mass_ratio=params["hand_mass_ratio"])


def run(ctx) -> dict:
    import json

    from geocage.mesh.parts import load_parts
    from geocage.reporting import recording, viewer

    grasp = json.loads((ctx.inputs["grasp"] / "grasp.json").read_text())
    parts = load_parts(ctx.inputs["parts"] / "parts.npz")
    options = {k: v for k, v in ctx.params.items()
               if k not in ("seed", "scale", "finger_length", "finger_motors", "pose_every")}
    hand = hand_of(grasp, ctx.params)
    pose_every = ctx.params.get("pose_every", 1)
    every = max(RECORD_EVERY, pose_every)  # the hand's links and the plots: every this many states and the last
    result = verify_grasp(parts, hand, grasp["metres_per_unit"], ctx.params["seed"],
                          record=True, record_every=every, **options)
    timeline = result.pop("timeline")
    simulation_time = result.pop("wall_time", None)  # in meta.json only: result.json stays deterministic
    record = result_record(ctx.label, ctx.params["seed"], result)
    write_record(ctx.out / "result.json", record)

    rr = recording.rr
    base = ctx.entity
    mpu = grasp["metres_per_unit"]
    steps = np.arange(len(timeline["time"]))
    posed = np.unique(np.r_[steps[::pose_every], steps[-1]])  # verify.pose_every: every k-th step and the last
    index = [rr.TimeColumn("sim_step", sequence=posed)]
    ctx.rec.send_columns(f"{base}/object", indexes=index, columns=rr.Transform3D.columns(
        translation=timeline["object_position"][posed], quaternion=timeline["object_quaternion"][posed]))
    if len(timeline["hand_position"]) == len(steps):
        ctx.rec.send_columns(f"{base}/hand", indexes=index, columns=rr.Transform3D.columns(
            translation=timeline["hand_position"][posed], quaternion=timeline["hand_quaternion"][posed]))
    else:  # no hand (a net that could not be placed): one fixed reference frame
        ctx.rec.log(f"{base}/hand", rr.Transform3D(translation=timeline["hand_position"][0],
                                                   quaternion=timeline["hand_quaternion"][0]), static=True)
    offsets = np.cumsum([0] + [len(v) for v, _ in parts])[:-1]  # one mesh: one chunk per task, not per part
    recording.log_mesh(ctx.rec, f"{base}/object/parts", np.concatenate([v for v, _ in parts]) * mpu,
                       np.concatenate([f + o for (_, f), o in zip(parts, offsets)]), color=(170, 170, 190))
    if grasp["hand"] == "net" and hand is not None:
        centres, radii = hand
        start = timeline["hand_position"][0]
        from scipy.spatial.transform import Rotation

        local = Rotation.from_quat(timeline["hand_quaternion"][0]).inv().apply(centres * mpu - start)
        ctx.rec.log(f"{base}/hand/net", rr.Points3D(local.astype(np.float32), radii=(radii * mpu).astype(np.float32),
                                                    colors=[(60, 90, 220)]), static=True)
    ctx.rec.log(base, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)  # metres, gravity along -z
    contact = timeline["contact"].astype(float)  # a step plot: only the steps where it changes (and the last)
    changes = np.flatnonzero(np.r_[True, contact[1:] != contact[:-1]] | (steps == steps[-1]))
    ctx.rec.log(f"{base}/plots/contact", rr.SeriesLines(interpolation_mode="StepAfter"), static=True)
    viewer.send_scalars(ctx.rec, f"{base}/plots/contact", steps[changes], contact[changes])
    sampled = np.unique(np.r_[steps[every::every], steps[-1]])
    viewer.send_scalars(ctx.rec, f"{base}/plots/distance", sampled, timeline["distance"][sampled])
    samples = timeline["hand_samples"]  # None for a net
    if samples is not None:
        viewer.log_hand(ctx.rec, base, samples["shapes"], samples["link_names"], samples["steps"],
                        samples["link_position"], samples["link_quaternion"])
        if samples["joint_names"]:
            viewer.send_scalars(ctx.rec, f"{base}/plots/joints", samples["steps"], samples["joint_angles"],
                                names=samples["joint_names"])
    recording.log_text(ctx.rec, f"{base}/result", f"passed: **{record['passed']}**, fell: {record['fell']}, "
                       f"final distance {record['final_distance']}, contact steps {record['contact_steps']}, "
                       f"simulated {record['steps']} of {record['scheduled_steps']} steps (stopped: {record['decided_by']})")
    return {"passed": record["passed"], "fell": record["fell"], "final_distance": record["final_distance"],
            "contact_steps": record["contact_steps"], "steps": record["steps"],
            "decided_by": record["decided_by"], "simulation_wall_time": simulation_time}
