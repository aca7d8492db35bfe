"""Approach and autoclose of an articulated hand (paper Sec. IV-D), on a live PyBullet world.

Every distance is PyBullet's ``getClosestPoints`` between the hand's links and the object
(metres). Functions take the client, the hand body and the object body explicitly and
change only the hand's base pose and joint angles (``angles``: {joint name: rad}, every
revolute joint, coupling followers included, updated in place).

Approach (``approach``)
    ``palm`` (the paper: "we gradually move the palm towards the surface until the
    distance to the surface reaches a small threshold"): the hand moves along the
    approach line by conservative advancement of the *palm* (a translation by t lowers a
    distance by at most t), until the palm (with the links that no closing joint can
    move away, such as the SDH's knuckles) is within ``clearance`` of the object. A
    finger link that would come closer than ``finger_clearance`` first stops the step
    short; the fingers that block are then opened further, a joint step at a time, at
    their proximal closing joint down to its lower limit, so each opens only as far as
    the palm needs (opening a distal joint would fold the tip back, where it cannot
    close round anything), and by at most ``max_opening`` beyond the preshape (the paper:
    up to the joint limits, ``max_opening`` infinite). If a blocking finger cannot open any
    further the approach ends short of the threshold (``reached`` False).
    ``any_link`` (this project before): the approach stops as soon as *any* link is within
    ``clearance``; no finger is opened.

Autoclose (``autoclose``)
    ``wrap`` (GraspIt!'s autoGrasp is the model): each finger closes its closing joints
    proximal first, every active finger by the same increment per step (opposing fingers
    stay opposed, the spread stays equal while nothing touches). A joint stops when its
    own link touches the object (or another finger) or at its upper limit; then the
    finger's next joint takes over, so distal joints keep closing after a proximal stop
    and the finger wraps. A touch of a *distal* link alone does not stop a proximal joint
    whose own link is free: the finger's next closing joint opens a step instead (down to
    its lower limit), as an underactuated finger's distal link yields, and the proximal
    joint carries on; only when no distal joint can yield does the proximal joint stop.
    ``staged`` (this project before): stage k moves the k-th closing joint of every finger
    together, and a finger leaves the stage as soon as any link that the joint moves
    touches; a distal touch stops the proximal joint.
    In both, a step of dq moves no point of a chain by more than ``reach * dq``
    (geocage.hands.spec.chain_reach) and steps are at most ``(distance - threshold / 2) /
    reach``, so nothing comes closer than half the touch threshold: nothing penetrates.
    With ``finger_collisions`` the distances to the other fingers' links count too.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from geocage.hands.spec import HandSpec, apply_couplings, chain_reach
from geocage.sim import tracing

APPROACHES = ("palm", "any_link")
AUTOCLOSES = ("wrap", "staged")


# ----------------------------------------------------------------- PyBullet bits


def set_joint_angles(client: int, body: int, indices: dict, angles: dict) -> None:
    """Reset joints to angles (rad), velocities to 0."""
    for name, angle in angles.items():
        p.resetJointState(body, indices[name], float(angle), 0.0, physicsClientId=client)
    tracing.notify(client, body)


def set_closing(client: int, body: int, spec: HandSpec, indices: dict, angles: dict, names) -> None:
    """Set the given joints (and the coupling followers of any of them) from ``angles``."""
    changed = set(names)
    full = apply_couplings(spec, {k: v for k, v in angles.items() if k not in spec.couplings})
    for follower, (leader, _) in spec.couplings.items():
        if leader in changed:
            angles[follower] = full[follower]
            changed.add(follower)
    set_joint_angles(client, body, indices, {name: angles[name] for name in changed})


def move_base(client: int, body: int, position: np.ndarray, orientation: np.ndarray) -> None:
    """Put the palm (base link) frame at a world pose.

    ``resetBasePositionAndOrientation`` places the base's *inertial* frame (unlike
    ``loadURDF``'s basePosition, which places the link frame), so the link-to-inertial
    offset is applied first.
    """
    local_position, local_orientation = p.getDynamicsInfo(body, -1, physicsClientId=client)[3:5]
    inertial = p.multiplyTransforms(np.asarray(position, dtype=float).tolist(),
                                    np.asarray(orientation, dtype=float).tolist(),
                                    local_position, local_orientation)
    p.resetBasePositionAndOrientation(body, inertial[0], inertial[1], physicsClientId=client)
    tracing.notify(client, body)


def link_distances(client: int, hand: int, obj: int, radius: float) -> dict:
    """``{link index: signed distance (m)}`` for the hand's links closer than
    ``radius`` to the object (-1 = palm); links farther away are left out."""
    out: dict = {}
    for point in p.getClosestPoints(hand, obj, radius, physicsClientId=client):
        link, distance = point[3], point[8]
        if distance < out.get(link, np.inf):
            out[link] = distance
    return out


def finger_gaps(client: int, hand: int, finger_of_link: dict, radius: float) -> dict:
    """``{link index: distance (m)}`` from each finger link to the nearest link of
    *another* finger, for pairs closer than ``radius`` (links of one finger and the
    palm are never compared)."""
    out: dict = {}
    for point in p.getClosestPoints(hand, hand, radius, physicsClientId=client):
        a, b, distance = point[3], point[4], point[8]
        finger_a, finger_b = finger_of_link.get(a), finger_of_link.get(b)
        if finger_a is None or finger_b is None or finger_a == finger_b:
            continue
        for link in (a, b):
            if distance < out.get(link, np.inf):
                out[link] = distance
    return out


def _distance(client: int, hand: int, obj: int, start: float, links: list | None = None) -> float:
    """Signed distance (m) of the hand (or of some of its links) to the object, searched outwards from ``start``."""
    radius = max(start, 1e-6)
    for _ in range(40):
        if links is None:
            points = p.getClosestPoints(hand, obj, radius, physicsClientId=client)
        else:
            points = [point for link in links
                      for point in p.getClosestPoints(hand, obj, radius, linkIndexA=link, physicsClientId=client)]
        if points:
            return float(min(point[8] for point in points))
        radius *= 4.0
    return np.inf


def _moves_closing(spec: HandSpec, joint) -> bool:
    """Whether a closing joint lies between the palm and this joint, or drives it or one of
    those by a coupling (then its link can be moved away)."""
    def driven(other) -> bool:
        leader = spec.couplings.get(other.name, (None, 0))[0]
        return other.closes or (leader is not None and spec.joint(leader).closes)

    return any(driven(other) for other in spec.ancestors(joint.name)) or (
        joint.name in spec.couplings and spec.joint(spec.couplings[joint.name][0]).closes)


# ----------------------------------------------------------------- approach


def approach(client: int, hand: int, obj: int, spec: HandSpec, indices: dict, angles: dict, *,
             centre: np.ndarray, direction: np.ndarray, orientation: np.ndarray, start_offset: float,
             clearance: float, finger_clearance: float, tolerance: float, max_iterations: int,
             joint_step: float, mode: str = "palm", max_opening: float = np.inf) -> dict:
    """Move the hand along the line ``centre + offset * direction`` (metres) towards the object.

    The palm frame starts ``start_offset`` out (clear of the object) and the offset shrinks
    (module doc). ``angles`` is updated in place with any opening. Returns ``position`` (3,),
    ``offset``, ``distance`` (of the palm, or of the whole hand for ``any_link``), ``travel``,
    ``reached`` (within tolerance of the clearance), ``opened`` ({joint: rad opened}) and
    ``iterations``. ``max_opening`` (rad) caps each proximal joint's opening beyond its
    angle in ``angles`` at the start.
    """
    if not max_opening >= 0:
        raise ValueError(f"max_opening must be >= 0 rad, got {max_opening}")
    if mode not in APPROACHES:
        raise ValueError(f"approach mode must be one of {APPROACHES}, got {mode!r}")
    tracing.set_phase("approach")
    offset = float(start_offset)
    move_base(client, hand, centre + offset * direction, orientation)
    finger_of_link = {indices[joint.name]: joint.finger for joint in spec.joints}
    start = dict(angles)
    travel, reached, iterations = 0.0, False, 0
    # the palm, and links on joints autoclose never moves (the SDH's knuckles): they cannot open
    rigid = [-1] + [indices[j.name] for j in spec.joints if not j.closes and not _moves_closing(spec, j)]
    palm = rigid if mode == "palm" else None
    distance = _distance(client, hand, obj, offset, palm)
    while iterations < max_iterations:
        iterations += 1
        gap = distance - clearance
        if gap <= tolerance * clearance:
            reached = True
            break
        if travel + gap > 2.0 * start_offset:  # past the whole object: nothing below the palm
            break
        step = gap
        if mode == "palm":
            near = link_distances(client, hand, obj, gap + finger_clearance)
            by_finger: dict = {}
            for link, value in near.items():
                finger = finger_of_link.get(link)
                if finger is not None:
                    by_finger[finger] = min(by_finger.get(finger, np.inf), value)
            room = min((value - finger_clearance for value in by_finger.values()), default=np.inf)
            step = min(gap, room)
            if step <= 1e-3 * clearance:
                blocking = [f for f, value in by_finger.items() if value - finger_clearance <= 1e-3 * clearance]
                if not _open_fingers(client, hand, obj, spec, indices, angles, blocking, joint_step,
                                     finger_clearance, start, max_opening):
                    break
                continue
        offset -= step
        travel += step
        move_base(client, hand, centre + offset * direction, orientation)
        distance = _distance(client, hand, obj, distance, palm)
    opened = {name: float(start[name] - angles[name]) for name in angles if angles[name] != start[name]}
    return {"position": centre + offset * direction, "offset": offset, "distance": float(distance),
            "travel": float(travel), "reached": bool(reached), "opened": opened, "iterations": iterations}


def _open_fingers(client, hand, obj, spec, indices, angles, fingers, joint_step, finger_clearance,
                  start, max_opening) -> bool:
    """Open each finger a step at its first closing joint that can still open (down to its
    lower limit, and at most ``max_opening`` below its angle in ``start``) and whose opening
    keeps the finger clear; False if some finger could not open at all."""
    every = True
    for finger in fingers:
        links = [indices[joint.name] for joint in spec.finger_joints(finger)]
        before = min(link_distances(client, hand, obj, 4 * finger_clearance + 1e-3).get(link, np.inf)
                     for link in links)
        done = False
        for joint in spec.driving_joints(finger)[:1]:  # the proximal joint: a folded-back tip cannot close
            lower = max(joint.lower, start[joint.name] - max_opening)
            if angles[joint.name] <= lower + 1e-9:
                continue
            old = angles[joint.name]
            angles[joint.name] = max(old - joint_step, lower)
            set_closing(client, hand, spec, indices, angles, [joint.name])
            after = min(link_distances(client, hand, obj, 4 * finger_clearance + 1e-3).get(link, np.inf)
                        for link in links)
            if after >= min(before, finger_clearance) - 1e-9:
                done = True
                break
            angles[joint.name] = old  # opening this joint swings the finger into the object
            set_closing(client, hand, spec, indices, angles, [joint.name])
        every = every and done
    return every


# ----------------------------------------------------------------- autoclose


def autoclose(client: int, hand: int, obj: int, spec: HandSpec, indices: dict, angles: dict, *,
              finger_length: float, threshold: float, joint_step: float, max_iterations: int,
              finger_collisions: bool, mode: str = "wrap") -> int:
    """Close the fingers (module doc); ``angles`` is updated in place. Returns the steps taken."""
    if mode not in AUTOCLOSES:
        raise ValueError(f"autoclose mode must be one of {AUTOCLOSES}, got {mode!r}")
    tracing.set_phase("autoclose")
    closing = {finger: spec.closing_joints(finger) for finger in spec.fingers}
    # links a joint moves: its own, those below it and those of the followers it drives
    moved = {joint.name: [indices[name] for name in spec.moved_joints(joint.name)]
             for finger in spec.fingers for joint in spec.finger_joints(finger)}
    finger_of_link = {indices[joint.name]: joint.finger for joint in spec.joints}
    reach = {joint.name: chain_reach(spec, joint.name, finger_length) for joint in spec.joints}
    if mode == "staged":
        return _staged(client, hand, obj, spec, indices, angles, closing, moved, finger_of_link, reach,
                       threshold, joint_step, max_iterations, finger_collisions)
    active = {finger: 0 for finger, joints in closing.items() if joints}
    iterations = 0
    while active and iterations < max_iterations:
        iterations += 1
        largest = max(reach[closing[f][i].name] for f, i in active.items())
        distances = link_distances(client, hand, obj, threshold + joint_step * largest)
        gaps = (finger_gaps(client, hand, finger_of_link, threshold + 2.0 * joint_step * largest)
                if finger_collisions else {})

        def nearest(link):
            return min(distances.get(link, np.inf), gaps.get(link, np.inf))

        steps = {}
        for finger, i in list(active.items()):
            joint = closing[finger][i]
            own = indices[joint.name]
            if nearest(own) <= threshold or angles[joint.name] >= joint.upper - 1e-12:
                _next_joint(active, closing, finger)
                continue
            distal = [link for link in moved[joint.name] if link != own]
            if any(nearest(link) <= threshold for link in distal):
                # the finger's tip touches first: a later joint yields so this one can go on
                if not _yield_distal(client, hand, obj, spec, indices, angles, closing[finger][i + 1:],
                                     moved, joint_step, threshold, finger_collisions, finger_of_link):
                    _next_joint(active, closing, finger)
                continue
            links = moved[joint.name]
            gap = min((gaps.get(link, np.inf) for link in links), default=np.inf)
            steps[finger] = min(joint_step, joint.upper - angles[joint.name],
                                (min(distances.get(link, np.inf) for link in links) - 0.5 * threshold)
                                / reach[joint.name],
                                (gap - 0.5 * threshold) / (2.0 * largest))
        if not steps:
            continue
        step = min(steps.values())  # the same increment for every finger: symmetry
        names = []
        for finger in steps:
            joint = closing[finger][active[finger]]
            angles[joint.name] = min(angles[joint.name] + step, joint.upper)
            names.append(joint.name)
        set_closing(client, hand, spec, indices, angles, names)
    return iterations


def _next_joint(active: dict, closing: dict, finger: str) -> None:
    active[finger] += 1
    if active[finger] >= len(closing[finger]):
        del active[finger]


def _yield_distal(client, hand, obj, spec, indices, angles, later, moved, joint_step, threshold,
                  finger_collisions, finger_of_link) -> bool:
    """Open the first of the ``later`` joints that can open a step without bringing its links
    closer than half the threshold to anything; False if none can."""
    for joint in later:
        if angles[joint.name] <= joint.lower + 1e-9:
            continue
        old = angles[joint.name]
        angles[joint.name] = max(old - joint_step, joint.lower)
        set_closing(client, hand, spec, indices, angles, [joint.name])
        distances = link_distances(client, hand, obj, threshold)
        gaps = finger_gaps(client, hand, finger_of_link, threshold) if finger_collisions else {}
        worst = min((min(distances.get(link, np.inf), gaps.get(link, np.inf)) for link in moved[joint.name]),
                    default=np.inf)
        if worst >= 0.5 * threshold:
            return True
        angles[joint.name] = old
        set_closing(client, hand, spec, indices, angles, [joint.name])
    return False


def _staged(client, hand, obj, spec, indices, angles, closing, moved, finger_of_link, reach, threshold,
            joint_step, max_iterations, finger_collisions) -> int:
    stages = max((len(joints) for joints in closing.values()), default=0)
    iterations = 0
    for stage in range(stages):
        active = {finger: joints[stage] for finger, joints in closing.items() if len(joints) > stage}
        while active and iterations < max_iterations:
            largest = max(reach[joint.name] for joint in active.values())
            distances = link_distances(client, hand, obj, threshold + joint_step * largest)
            # two fingers moving at once approach each other at up to twice the speed
            gaps = (finger_gaps(client, hand, finger_of_link, threshold + 2.0 * joint_step * largest)
                    if finger_collisions else {})
            steps = {}
            for finger, joint in list(active.items()):
                nearest = min(distances.get(link, np.inf) for link in moved[joint.name])
                gap = min((gaps.get(link, np.inf) for link in moved[joint.name]), default=np.inf)
                room = joint.upper - angles[joint.name]
                if nearest <= threshold or gap <= threshold or room <= 1e-12:
                    del active[finger]
                    continue
                steps[finger] = min(joint_step, room, (nearest - 0.5 * threshold) / reach[joint.name],
                                    (gap - 0.5 * threshold) / (2.0 * largest))
            if not steps:
                break
            step = min(steps.values())  # the same increment for every finger: symmetry
            names = []
            for finger in steps:
                name = active[finger].name
                angles[name] = min(angles[name] + step, active[finger].upper)
                names.append(name)
            set_closing(client, hand, spec, indices, angles, names)
            iterations += 1
    return iterations
