"""The hands a run can name: the hand files under ``data/hands/`` (or another folder),
each loaded and validated into a :class:`~geocage.hands.spec.HandSpec` (a URDF hand
through :mod:`geocage.hands.urdf`), and the digest of what a hand is made of, which
every grasp's cache key holds."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from geocage.hands.spec import (HANDS_DIR, FingerFile, HandFile, HandSpec, HandSpecError, JointSpec, SegmentFile,
                                apply_couplings, fail_hand_file, format_errors, read_yaml, resolve_extends)
from geocage.hands.urdf import file_digest, load_urdf_hand


def available_hands(folder: Path | str | None = None) -> list[str]:
    """Names of the hand files in ``folder`` (default data/hands), sorted."""
    return sorted(path.stem for path in Path(HANDS_DIR if folder is None else folder).glob("*.yaml"))


def hand_digest(name: str, *, folder: Path | str | None = None) -> str:
    """sha256 of what a hand is made from: its file (and the file it extends), and for a URDF
    hand the URDF and its meshes. Part of the cache key of every task that uses the hand."""
    import hashlib

    folder = HANDS_DIR if folder is None else Path(folder)
    path = folder / f"{name}.yaml"
    digest = hashlib.sha256()
    data = read_yaml(path)
    digest.update(path.read_bytes())
    seen = {path}
    while isinstance(data.get("extends"), str):
        path = path.parent / f"{data['extends']}.yaml"
        if path in seen:
            break
        seen.add(path)
        digest.update(path.read_bytes())
        data = read_yaml(path)
    if "urdf" in data:
        digest.update(file_digest(folder / f"{name}.yaml", data).encode())
    return digest.hexdigest()


def load_hand(name: str, *, folder: Path | str | None = None) -> HandSpec:
    """Load and validate ``<folder>/<name>.yaml`` (default folder: data/hands).

    Raises
    ------
    HandSpecError
        With a message ``"<file>: <key>: <what is wrong>"``.
    """
    folder = HANDS_DIR if folder is None else Path(folder)
    path = folder / f"{name}.yaml"
    data = read_yaml(path)
    if "urdf" in data:
        return load_urdf_hand(path, data)
    data = resolve_extends(path, data)
    try:
        hand = HandFile.model_validate(data)
    except ValidationError as error:
        raise HandSpecError(format_errors(path, error)) from None
    if hand.name != name:
        fail_hand_file(path, "name", f"must match the file name {name!r}, got {hand.name!r}")

    joints, fingers = _finger_joints(path, hand)
    by_name = {joint.name: joint for joint in joints}
    couplings = _couplings(path, hand, by_name)

    for cage in hand.cages:
        if cage not in hand.preshapes:
            fail_hand_file(path, "preshapes", f"no preshape for cage {cage!r} listed in cages")
    spec = HandSpec(name=hand.name, path=path, description=hand.description.strip(),
                    sources=tuple(hand.sources), cages=tuple(hand.cages), palm=hand.palm,
                    fingers=tuple(fingers), joints=tuple(joints), couplings=couplings,
                    preshapes={}, mass=float(hand.mass_kg), approach=hand.approach)
    preshapes = _preshapes(path, hand, spec, by_name, couplings)
    return replace(spec, preshapes=preshapes)


def _finger_joints(path: Path, hand: HandFile) -> tuple[list[JointSpec], list[str]]:
    """Every finger's segment joints, fingers in file order, each root to tip, and the finger
    names; checks the names are unique and the finger models exist and are well formed.

    path : the hand file (for messages); hand : the validated file -> (joints, finger names)."""
    default_colour = hand.finger_colour or (0.85, 0.55, 0.2, 1.0)
    joints: list[JointSpec] = []
    fingers = []
    for index, finger in enumerate(hand.fingers):
        key = f"fingers.{index}"
        if finger.name in fingers:
            fail_hand_file(path, f"{key}.name", f"duplicate finger name {finger.name!r}")
        fingers.append(finger.name)
        if finger.model not in hand.finger_models:
            fail_hand_file(path, f"{key}.model", f"unknown finger model {finger.model!r}; "
                                                 f"finger_models has {sorted(hand.finger_models)}")
        segments = hand.finger_models[finger.model]
        if not segments:
            fail_hand_file(path, f"finger_models.{finger.model}", "needs at least one segment")
        local = [segment.name for segment in segments]
        if len(set(local)) != len(local):
            fail_hand_file(path, f"finger_models.{finger.model}", f"duplicate segment names {local}")
        joints.extend(_segment_joints(path, hand, finger, segments, default_colour))
    return joints, fingers


def _segment_joints(path: Path, hand: HandFile, finger: FingerFile, segments: list[SegmentFile],
                    default_colour: tuple) -> list[JointSpec]:
    """The joints of one finger's segments, root to tip: the first at the finger's mount (in
    the palm frame), each next one at its ``offset`` or ``length`` along the previous
    segment's x, lengths in F_l, angles in rad; ``default_colour`` (rgba) for segments
    without their own."""
    joints = []
    parent = "palm"
    previous = None
    for segment in segments:
        if previous is None:
            xyz = finger.mount.position() + (np.asarray(segment.offset)
                                             if segment.offset is not None else 0.0)
            rpy = np.radians(finger.mount.rpy_deg)
        else:
            xyz = (np.asarray(segment.offset, dtype=np.float64) if segment.offset is not None
                   else np.array([previous.length, 0.0, 0.0]))
            rpy = np.zeros(3)
        revolute = segment.joint == "revolute"
        axis = np.asarray(segment.axis, dtype=np.float64)
        torque = hand.joint_torque_nm.get(segment.name, hand.joint_torque_nm.get("default"))
        if revolute and (torque is None or not torque > 0):
            fail_hand_file(path, "joint_torque_nm", f"needs a torque > 0 for segment {segment.name!r} "
                                                    f"(or a 'default'), got {torque!r}")
        joint = JointSpec(
            name=f"{finger.name}_{segment.name}", finger=finger.name, parent=parent,
            origin_xyz=np.asarray(xyz, dtype=np.float64), origin_rpy=rpy,
            kind=segment.joint, axis=axis / np.linalg.norm(axis),
            lower=float(np.radians(segment.limits_deg[0])) if revolute else 0.0,
            upper=float(np.radians(segment.limits_deg[1])) if revolute else 0.0,
            closes=bool(revolute and (segment.closes is None or segment.closes)),
            length=segment.length, width=segment.width, thickness=segment.thickness,
            colour=tuple(segment.colour or default_colour),
            max_torque=float(torque) if revolute else 0.0)
        joints.append(joint)
        parent = f"{joint.name}_link"
        previous = segment
    return joints


def _couplings(path: Path, hand: HandFile, by_name: dict) -> dict[str, tuple[str, float]]:
    """{follower: (leader, multiplier)} of the file's ``couplings``, checked: both are revolute
    joints with ``closes: false``, a follower has one leader, and no leader is a follower.

    by_name : {joint name: JointSpec}."""
    couplings = {}
    for index, coupling in enumerate(hand.couplings):
        key = f"couplings.{index}"
        for role in ("leader", "follower"):
            joint = by_name.get(getattr(coupling, role))
            if joint is None or joint.kind != "revolute":
                fail_hand_file(path, f"{key}.{role}", f"{getattr(coupling, role)!r} is not a revolute "
                                                      f"joint of this hand")
            if joint.closes:
                fail_hand_file(path, f"{key}.{role}", f"coupled joint {joint.name!r} must have "
                                                      f"closes: false (autoclose moves joints one by one)")
        if coupling.follower in couplings or coupling.follower == coupling.leader:
            fail_hand_file(path, f"{key}.follower", f"{coupling.follower!r} is already driven")
        couplings[coupling.follower] = (coupling.leader, float(coupling.multiplier))
    for follower, (leader, _) in couplings.items():
        if leader in couplings:
            fail_hand_file(path, "couplings", f"leader {leader!r} is itself a follower")
    return couplings


def _preshapes(path: Path, hand: HandFile, spec: HandSpec, by_name: dict, couplings: dict) -> dict:
    """{cage: {revolute joint: angle (rad)}} of the file's ``preshapes`` (degrees), checked
    against the joint limits, coupling followers filled in.

    spec : the hand (preshapes not yet set); by_name : {joint name: JointSpec}; couplings :
    {follower: (leader, multiplier)}."""
    preshapes = {}
    for cage, angles in hand.preshapes.items():
        for joint_name, degrees in angles.items():
            key = f"preshapes.{cage}.{joint_name}"
            joint = by_name.get(joint_name)
            if joint is None or joint.kind != "revolute":
                fail_hand_file(path, key, f"not a revolute joint of this hand; joints are "
                                          f"{spec.revolute_joints}")
            if joint_name in couplings:
                fail_hand_file(path, key, f"is driven by {couplings[joint_name][0]!r}; set the leader")
            if not np.radians(degrees) >= joint.lower - 1e-12 or \
                    not np.radians(degrees) <= joint.upper + 1e-12:
                fail_hand_file(path, key, f"{degrees} deg is outside the joint's limits "
                                          f"[{np.degrees(joint.lower):g}, {np.degrees(joint.upper):g}] deg")
        full = apply_couplings(spec, {name: float(np.radians(value))
                                      for name, value in angles.items()})
        for follower in couplings:
            joint = by_name[follower]
            if not joint.lower - 1e-9 <= full[follower] <= joint.upper + 1e-9:
                fail_hand_file(path, f"preshapes.{cage}", f"coupled {follower!r} would be at "
                                                          f"{np.degrees(full[follower]):g} deg, outside "
                                                          f"its limits")
        preshapes[cage] = full
    return preshapes
