"""Place an articulated hand over a geodesic ball and close it (paper Section IV-D).

"The hand base is first placed at a certain distance from p along the surface normal
direction. A suitable preshape is then adopted and the hand base orientation is set
to be parallel to the surface and, for the circle caging case, the main axis along
the stretched fingers is aligned orthogonal to the main axis of G_r(p). [...] Next,
we gradually move the palm towards the surface until the distance to the surface
reaches a small threshold, varying with the object size. In the final phase, we
perform a standard autoclose procedure: we move the finger segments (starting from
those closest to the palm) towards the object until the distance between each
segment and the object is smaller than a fixed threshold value. This is done
preserving the opposing finger configuration for the circle, and the equal angular
spread between the fingers for the sphere caging case."

How it is done here (every distance is PyBullet's ``getClosestPoints`` between the
hand's links and the object's convex parts, built exactly as the verifier builds
them, hulls inset by PyBullet's margin):

1. Hand frame (see geocage.hands): z = -n (the palm faces the object), x = the unit
   vector across the ball's major axis A in the tangent plane (x = A x n / |A x n|;
   used for S1, and for S2 too, where it only fixes the hand's roll; a world axis if
   A is parallel to n).
2. The hand, in its preshape, starts with its nearest point ``approach_distance``
   (object units) above p along n.
3. Approach by conservative advancement: translate along -n by (distance -
   palm_clearance); a translation by t lowers the distance by at most t, so the
   hand never gets closer than ``palm_clearance`` (object units) and no step
   overshoots. Stops within ``approach_tolerance`` x palm_clearance of the target.
4. Autoclose in stages: stage k moves the k-th closing joint (proximal first) of
   every finger together, by the same angle at every step, so the fingers keep
   their symmetry (equal spread for S2, opposition for S1); a finger leaves the stage
   when a segment that the joint moves is within ``close_threshold`` (fraction of
   F_l) of the object, or at the joint's upper limit. A step of dq moves no point of
   the chain by more than ``reach * dq`` (geocage.hands.chain_reach), and steps are
   at most ``(distance - close_threshold / 2) / reach``, so no segment ever comes
   closer than half the threshold: nothing penetrates. Fingers of one hand pass
   through each other (PyBullet's default for a body's own links, in the caging test
   too) unless ``finger_collisions`` is set: then a finger also stops within the
   threshold of another finger, and the caging test lets fingers collide.

Frames and units: the world frame is the object frame scaled by ``metres_per_unit``;
hand sizes scale with ``finger_length`` (metres).
"""

from __future__ import annotations

import os
import tempfile
import time
from typing import Sequence

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from geocage import physics
from geocage.hands import HandSpec, chain_reach, hand_urdf, load_hand
from geocage.physics import HandBody, HandBuilder, HandContext

GRAVITY = 9.81  # m/s^2, for the motor torque scale only


# ----------------------------------------------------------------- PyBullet bits


def load_hand_body(client: int, spec: HandSpec, finger_length: float, *,
                   position: np.ndarray, orientation: np.ndarray, total_mass: float = 1.0,
                   fixed_base: bool = False, finger_collisions: bool = False) -> tuple[int, dict]:
    """Load the hand's URDF with its palm frame at a world pose.

    ``finger_collisions`` lets the links of different fingers collide with each
    other (a link never collides with its ancestors: its own finger and the palm).
    Returns the body id and ``{joint name: PyBullet joint index}`` for every joint
    (the index is also that of the joint's child link).
    """
    flags = p.URDF_USE_INERTIA_FROM_FILE
    if finger_collisions:
        flags |= p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS
    urdf = hand_urdf(spec, finger_length, total_mass=total_mass)
    with tempfile.TemporaryDirectory(prefix="geocage_hand_") as folder:
        path = os.path.join(folder, f"{spec.name}.urdf")
        with open(path, "w") as handle:
            handle.write(urdf)
        body = p.loadURDF(path, basePosition=np.asarray(position, dtype=float).tolist(),
                          baseOrientation=np.asarray(orientation, dtype=float).tolist(),
                          useFixedBase=fixed_base, flags=flags,
                          physicsClientId=client)
    indices = {p.getJointInfo(body, index, physicsClientId=client)[1].decode(): index
               for index in range(p.getNumJoints(body, physicsClientId=client))}
    return body, indices


def set_joint_angles(client: int, body: int, indices: dict, angles: dict) -> None:
    """Reset joints to angles (rad), velocities to 0."""
    for name, angle in angles.items():
        p.resetJointState(body, indices[name], float(angle), 0.0, physicsClientId=client)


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


def link_distances(client: int, hand: int, obj: int, radius: float) -> dict:
    """``{link index: signed distance (m)}`` for the hand's links closer than
    ``radius`` to the object (-1 = palm); links farther away are left out."""
    out: dict = {}
    for point in p.getClosestPoints(hand, obj, radius, physicsClientId=client):
        link, distance = point[3], point[8]
        if distance < out.get(link, np.inf):
            out[link] = distance
    return out


def hand_extent_along_z(client: int, body: int) -> float:
    """How far (m) the hand reaches beyond its palm face along the palm normal, with
    the palm at the world origin and world axes (conservative: link bounding boxes)."""
    move_base(client, body, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    return max(0.0, float(physics.aabb(client, body)[1][2]))


# ------------------------------------------------------------------- placement


def palm_orientation(normal: np.ndarray, axis: np.ndarray | None) -> np.ndarray:
    """Quaternion (xyzw) of the hand frame: z = -normal, x = axis x normal normalised
    (across the major axis, in the tangent plane); a world axis if ``axis`` is None
    or parallel to the normal.

    normal : (3,) float, outward; axis : (3,) float or None -> (4,) float
    """
    n = np.asarray(normal, dtype=np.float64).reshape(3)
    if not np.linalg.norm(n) > 0:
        raise ValueError(f"normal must be a non-zero (3,) vector, got {normal}")
    n = n / np.linalg.norm(n)
    x = None
    if axis is not None:
        x = np.cross(np.asarray(axis, dtype=np.float64).reshape(3), n)
        if np.linalg.norm(x) < 1e-9 * max(np.linalg.norm(axis), 1e-300):
            x = None
    if x is None:
        helper = np.eye(3)[np.argmin(np.abs(n))]
        x = np.cross(helper, n)
    x /= np.linalg.norm(x)
    z = -n
    y = np.cross(z, x)
    return Rotation.from_matrix(np.column_stack([x, y, z])).as_quat()


def _check_vector(value, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be a finite (3,) vector, got shape {array.shape}")
    return array


def synthesize_hand_grasp(parts: Sequence[tuple[np.ndarray, np.ndarray]], hand_name: str,
                          point: np.ndarray, normal: np.ndarray, axis: np.ndarray | None,
                          cage: str, metres_per_unit: float, *,
                          finger_length: float = 0.155, approach_distance: float = 0.5,
                          palm_clearance: float = 0.05, approach_tolerance: float = 0.1,
                          max_approach_iterations: int = 50, close_threshold: float = 0.01,
                          joint_step: float = 0.05, max_close_iterations: int = 4000,
                          finger_collisions: bool = False, inset_margin: bool = True,
                          spec: HandSpec | None = None) -> dict:
    """Place a hand over a grasp point, approach, and autoclose it (paper IV-D).

    Parameters
    ----------
    parts : list of ((k, 3) float, (m, 3) int)
        The object's convex parts, object units (bounding radius 1).
    hand_name : str
        One of geocage.hands.HAND_NAMES.
    point : (3,) float
        Grasp centre p on the surface, object units.
    normal : (3,) float
        Outward surface normal at p.
    axis : (3,) float or None
        Major axis A_r(p) of the ball; the stretched fingers (hand x) are laid across
        it. Needed for S1; for S2 it only fixes the roll (None: a world axis).
    cage : "S2" | "S1"
        Selects the preshape; must be one of the hand's cages.
    metres_per_unit : float
        metres = object units x metres_per_unit (s F_l / pi at scale s).
    finger_length : float
        F_l, metres; the hand's size.
    approach_distance : float
        Object units: gap between p and the hand's nearest point (along the normal)
        at the start.
    palm_clearance : float
        Object units: the approach stops when the hand is this close to the object.
    approach_tolerance : float
        Stop the approach within this fraction of palm_clearance above it.
    max_approach_iterations : int
        Conservative-advancement steps at most (slow only when the hand slides past
        the object sideways).
    close_threshold : float
        Fraction of F_l: a finger stops closing a joint once a segment it moves is
        this close to the object.
    joint_step : float
        Largest joint increment of autoclose, rad (smaller near the object).
    max_close_iterations : int
        Autoclose steps at most, over all stages.
    finger_collisions : bool
        Also stop a finger when a segment it moves comes within ``close_threshold``
        of another finger (fingers of one hand otherwise pass through each other, as
        PyBullet's default, no self-collision, has them do in the caging test too);
        the builder then turns on collisions between fingers in the caging test.
    inset_margin : bool
        Build the object as the verifier does (hulls inset by PyBullet's margin).
    spec : HandSpec, optional
        A hand already loaded (default: ``load_hand(hand_name)``).

    Returns
    -------
    dict (JSON-serialisable)
        ``hand``, ``cage``, ``finger_length``, ``metres_per_unit``,
        ``base_position`` (3,) and ``base_orientation`` (4, xyzw): the palm frame in
        the world (metres); ``joint_names`` and ``joint_angles`` (rad): every revolute
        URDF joint, coupling followers included; ``dof``; ``preshape``
        ({joint: rad}); ``fingers``: {finger: {``touching``, ``at_limit``,
        ``min_distance`` (m), with finger_collisions also ``against_finger``}};
        ``all_fingers_closed`` (each finger touching, at its limits, or against
        another finger); ``min_distance`` (m, hand to object, negative = penetration);
        ``palm_distance`` (m, after the approach); ``approach_travel`` (m);
        ``close_iterations``; ``wall_time`` (s); ``parameters``.
    """
    started = time.perf_counter()
    spec = load_hand(hand_name) if spec is None else spec
    if cage not in spec.cages:
        raise ValueError(f"hand {spec.name!r} is used for cages {list(spec.cages)}, got {cage!r}")
    if metres_per_unit <= 0 or finger_length <= 0:
        raise ValueError(f"metres_per_unit and finger_length must be > 0, got "
                         f"{metres_per_unit}, {finger_length}")
    if not (approach_distance > 0 and palm_clearance > 0 and close_threshold > 0
            and joint_step > 0):
        raise ValueError("approach_distance, palm_clearance, close_threshold and joint_step "
                         "must be > 0")
    point = _check_vector(point, "point")
    normal = _check_vector(normal, "normal")
    if axis is not None:
        axis = _check_vector(axis, "axis")
    if cage == "S1" and axis is None:
        raise ValueError("an S1 grasp needs the ball's major axis")
    n = normal / np.linalg.norm(normal)
    orientation = palm_orientation(n, axis)
    clearance = palm_clearance * metres_per_unit
    threshold = close_threshold * finger_length
    preshape = dict(spec.preshapes[cage])

    with physics.simulation(gravity=0.0) as client:
        obj = physics.create_convex_body(client, parts, metres_per_unit=metres_per_unit,
                                         density=1000.0, friction=1.0,
                                         inset_margin=inset_margin)
        hand, indices = load_hand_body(client, spec, finger_length, position=np.zeros(3),
                                       orientation=np.array([0.0, 0.0, 0.0, 1.0]),
                                       fixed_base=True)
        set_joint_angles(client, hand, indices, preshape)
        reach_z = hand_extent_along_z(client, hand)

        # 2. start above p, backed off further if the start already touches
        surface = point * metres_per_unit
        offset = approach_distance * metres_per_unit + reach_z
        move_base(client, hand, surface + offset * n, orientation)
        distance = physics.closest_distance(client, hand, obj.body_id, offset)
        for _ in range(20):
            if distance >= clearance:
                break
            offset += approach_distance * metres_per_unit + reach_z
            move_base(client, hand, surface + offset * n, orientation)
            distance = physics.closest_distance(client, hand, obj.body_id, offset)
        blocked = distance < clearance

        # 3. conservative advancement along -n
        travel = 0.0
        limit = offset + 2.0 * metres_per_unit  # past the whole object: nothing below
        for _ in range(max_approach_iterations):
            gap = distance - clearance
            if blocked or gap <= approach_tolerance * clearance or travel + gap > limit:
                break
            offset -= gap
            travel += gap
            move_base(client, hand, surface + offset * n, orientation)
            distance = physics.closest_distance(client, hand, obj.body_id, distance + gap)
        base_position = surface + offset * n
        palm_distance = distance

        # 4. autoclose
        angles, iterations = _autoclose(client, hand, obj.body_id, spec, indices, preshape,
                                        finger_length=finger_length, threshold=threshold,
                                        joint_step=joint_step,
                                        max_iterations=max_close_iterations,
                                        finger_collisions=finger_collisions)
        fingers = _finger_status(client, hand, obj.body_id, spec, indices, angles,
                                 threshold, finger_length, finger_collisions)
        min_distance = physics.closest_distance(client, hand, obj.body_id, threshold)

    names = spec.revolute_joints
    return {
        "hand": spec.name,
        "cage": cage,
        "finger_length": float(finger_length),
        "metres_per_unit": float(metres_per_unit),
        "base_position": [float(v) for v in base_position],
        "base_orientation": [float(v) for v in orientation],
        "joint_names": names,
        "joint_angles": [float(angles[name]) for name in names],
        "dof": spec.dof,
        "preshape": {name: float(preshape[name]) for name in names},
        "fingers": fingers,
        "all_fingers_closed": bool(all(f["touching"] or f["at_limit"] or f.get("against_finger")
                                       for f in fingers.values())),
        "min_distance": float(min_distance),
        "palm_distance": float(palm_distance),
        "approach_blocked": bool(blocked),
        "approach_travel": float(travel),
        "close_iterations": int(iterations),
        "wall_time": time.perf_counter() - started,
        "parameters": {"approach_distance": approach_distance, "palm_clearance": palm_clearance,
                       "approach_tolerance": approach_tolerance, "close_threshold": close_threshold,
                       "joint_step": joint_step, "inset_margin": inset_margin,
                       "finger_collisions": finger_collisions},
    }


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


def _autoclose(client: int, hand: int, obj: int, spec: HandSpec, indices: dict,
               preshape: dict, *, finger_length: float, threshold: float, joint_step: float,
               max_iterations: int, finger_collisions: bool) -> tuple[dict, int]:
    """Close the fingers stage by stage (see the module docstring); returns the joint
    angles {name: rad} and the number of steps taken."""
    angles = dict(preshape)
    closing = {finger: spec.closing_joints(finger) for finger in spec.fingers}
    # links a joint moves: its own and those of the finger's later joints
    moved = {}
    for finger in spec.fingers:
        chain = [joint.name for joint in spec.finger_joints(finger)]
        for start, name in enumerate(chain):
            moved[name] = [indices[other] for other in chain[start:]]
    finger_of_link = {indices[joint.name]: joint.finger for joint in spec.joints}
    stages = max((len(joints) for joints in closing.values()), default=0)
    iterations = 0
    for stage in range(stages):
        active = {finger: joints[stage] for finger, joints in closing.items()
                  if len(joints) > stage}
        reach = {finger: chain_reach(spec, joint.name, finger_length)
                 for finger, joint in active.items()}
        while active and iterations < max_iterations:
            largest = max(reach[finger] for finger in active)
            distances = link_distances(client, hand, obj, threshold + joint_step * largest)
            # two fingers moving at once approach each other at up to twice the speed
            gaps = (finger_gaps(client, hand, finger_of_link,
                                threshold + 2.0 * joint_step * largest)
                    if finger_collisions else {})
            steps = {}
            for finger, joint in list(active.items()):
                nearest = min(distances.get(link, np.inf) for link in moved[joint.name])
                gap = min((gaps.get(link, np.inf) for link in moved[joint.name]),
                          default=np.inf)
                room = joint.upper - angles[joint.name]
                if nearest <= threshold or gap <= threshold or room <= 1e-12:
                    del active[finger]
                    continue
                steps[finger] = min(joint_step, room,
                                    (nearest - 0.5 * threshold) / reach[finger],
                                    (gap - 0.5 * threshold) / (2.0 * largest))
            if not steps:
                break
            step = min(steps.values())  # the same increment for every finger: symmetry
            for finger in steps:
                name = active[finger].name
                angles[name] = min(angles[name] + step, active[finger].upper)
            set_joint_angles(client, hand, indices,
                             {active[finger].name: angles[active[finger].name] for finger in steps})
            iterations += 1
    return angles, iterations


def _finger_status(client: int, hand: int, obj: int, spec: HandSpec, indices: dict,
                   angles: dict, threshold: float, finger_length: float,
                   finger_collisions: bool) -> dict:
    distances = link_distances(client, hand, obj, 4.0 * finger_length)
    finger_of_link = {indices[joint.name]: joint.finger for joint in spec.joints}
    gaps = finger_gaps(client, hand, finger_of_link, 2.0 * threshold) if finger_collisions else {}
    status = {}
    for finger in spec.fingers:
        links = [indices[joint.name] for joint in spec.finger_joints(finger)]
        nearest = min(distances.get(link, np.inf) for link in links)
        gap = min(gaps.get(link, np.inf) for link in links)
        at_limit = all(angles[joint.name] >= joint.upper - 1e-9
                       for joint in spec.closing_joints(finger))
        status[finger] = {"touching": bool(nearest <= threshold * (1 + 1e-6)),
                          "at_limit": bool(at_limit),
                          "min_distance": float(nearest) if np.isfinite(nearest) else None}
        if finger_collisions:
            status[finger]["against_finger"] = bool(gap <= threshold * (1 + 1e-6))
    return status


# ------------------------------------------------------------------ verification


def articulated_hand_builder(grasp: dict, finger_length: float | None = None, *,
                             mass_ratio: float = 10.0, torque_factor: float = 10.0,
                             position_gain: float = 0.3, velocity_gain: float = 1.0,
                             spec: HandSpec | None = None) -> HandBuilder:
    """Hand builder (geocage.physics.HandBuilder) for ``stages.verify.verify_grasp``.

    The builder loads the hand's URDF with its palm at the grasp's base pose, resets
    every joint to its closed angle and holds it there with a POSITION_CONTROL motor.
    The hand's reference frame is the palm frame. Fingers collide with each other in
    the simulation if the grasp was synthesized with ``finger_collisions``.

    Parameters
    ----------
    grasp : dict
        What :func:`synthesize_hand_grasp` returned.
    finger_length : float, optional
        F_l, metres; default (and must equal) the grasp's.
    mass_ratio : float
        Hand mass as a multiple of the object's (as for the net of points).
    torque_factor : float
        Each joint motor's force limit is ``torque_factor x (hand + object mass) x g x
        F_l`` (N m): enough to hold the whole load at a finger's length.
    position_gain, velocity_gain : float
        PyBullet's position-control gains.
    spec : HandSpec, optional
        A hand already loaded (default: ``load_hand(grasp["hand"])``).
    """
    spec = load_hand(grasp["hand"]) if spec is None else spec
    if finger_length is None:
        finger_length = float(grasp["finger_length"])
    elif abs(finger_length - grasp["finger_length"]) > 1e-12 * finger_length:
        raise ValueError(f"finger_length {finger_length} differs from the grasp's "
                         f"{grasp['finger_length']}")
    if mass_ratio <= 0 or torque_factor <= 0:
        raise ValueError(f"mass_ratio and torque_factor must be > 0, got {mass_ratio}, "
                         f"{torque_factor}")
    position = np.asarray(grasp["base_position"], dtype=np.float64)
    orientation = np.asarray(grasp["base_orientation"], dtype=np.float64)
    angles = dict(zip(grasp["joint_names"], grasp["joint_angles"]))
    grasp_scale = float(grasp["metres_per_unit"])
    finger_collisions = bool(grasp.get("parameters", {}).get("finger_collisions", False))

    def build(client: int, context: HandContext) -> HandBody:
        if abs(context.metres_per_unit - grasp_scale) > 1e-9 * grasp_scale:
            raise ValueError(f"the grasp was made at {grasp_scale} m per unit, the "
                             f"simulation runs at {context.metres_per_unit}")
        hand_mass = mass_ratio * context.object_mass
        body, indices = load_hand_body(client, spec, finger_length, position=position,
                                       orientation=orientation, total_mass=hand_mass,
                                       finger_collisions=finger_collisions)
        set_joint_angles(client, body, indices, angles)
        names = list(angles)
        force = torque_factor * (hand_mass + context.object_mass) * GRAVITY * finger_length
        p.setJointMotorControlArray(
            body, [indices[name] for name in names], p.POSITION_CONTROL,
            targetPositions=[float(angles[name]) for name in names],
            targetVelocities=[0.0] * len(names), forces=[force] * len(names),
            positionGains=[position_gain] * len(names),
            velocityGains=[velocity_gain] * len(names), physicsClientId=client)
        physics.set_contact_properties(client, body, context.friction)
        return HandBody(body, position.copy(), orientation.copy())

    return build


