"""The closed hand of a grasp artefact (``grasp.json``), built in one place for every stage
that needs it: verify shakes it, certify holds it fixed, and synthesize's recording draws
it. A net of points is its spheres; an articulated hand is loaded at its base pose and
set to the closed joint angles synthesize found.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from geocage.grasp.closing import set_joint_angles
from geocage.grasp.synthesis import FINGER_MOTORS, GRAVITY, SQUEEZE_RAD, load_hand_body
from geocage.hands.library import load_hand
from geocage.hands.spec import HandSpec
from geocage.sim import physics
from geocage.sim.hand import HandSampler
from geocage.sim.physics import HandBody, HandBuilder, HandContext


def articulated_hand_builder(grasp: dict, finger_length: float | None = None, *, motors: str = "rigid",
                             mass_ratio: float = 10.0, torque_factor: float = 10.0,
                             position_gain: float = 0.3, velocity_gain: float = 1.0,
                             spec: HandSpec | None = None) -> HandBuilder:
    """Hand builder (geocage.sim.physics.HandBuilder) for ``geocage.sim.shake.verify_grasp`` and
    ``geocage.sim.escape.certify_grasp``.

    The builder loads the hand's URDF with its palm at the grasp's base pose, resets
    every joint to its closed angle and holds it there with a POSITION_CONTROL motor
    (targets: the closed angles, which autoclose leaves just clear of the object, so the
    motors hold the pose and do not squeeze). The hand's reference frame is the palm
    frame. Fingers collide with each other if the grasp was synthesized with
    ``finger_collisions``.

    Parameters
    ----------
    grasp : dict
        What :func:`geocage.grasp.synthesis.synthesize_hand_grasp` returned (the fields of
        an articulated hand's ``grasp.json``).
    finger_length : float, optional
        F_l, metres; default (and must equal) the grasp's.
    motors : {"rigid", "spec", "squeeze"}
        ``rigid`` (the default): every motor's torque limit is ``torque_factor x (hand +
        object mass) x g x F_l``, so the joints hold the closed configuration, which is what
        a cage is defined for (the paper's hands; this mode was called ``legacy``).
        ``spec``: each motor's limit is the hand file's ``joint_torque_nm`` (datasheet values
        for the SDH, which give way under the heavier Table I objects).
        ``squeeze``: the rigid motors' limits, but every revolute closing joint is driven
        ``SQUEEZE_RAD`` past its closed angle (within its upper limit; a prismatic joint keeps
        its closed value), so a finger that touches presses on the object with up to that
        torque: a friction grasp, for the motor ablation (benchmarks/ablation_motors.py),
        never the Table I verdict.
        In every mode the links weigh ``mass_ratio`` x the object in all.
    mass_ratio : float
        Hand mass / object mass.
    torque_factor : float
        ``rigid`` and ``squeeze`` (``spec`` takes the hand file's limits).
    position_gain, velocity_gain : float
        PyBullet's position-control gains.
    spec : HandSpec, optional
        A hand already loaded (default: ``load_hand(grasp["hand"])``).
    """
    spec = load_hand(grasp["hand"]) if spec is None else spec
    finger_length = _check_builder_options(grasp, finger_length, motors, mass_ratio, torque_factor)
    position = np.asarray(grasp["base_position"], dtype=np.float64)
    orientation = np.asarray(grasp["base_orientation"], dtype=np.float64)
    angles = dict(zip(grasp["joint_names"], grasp["joint_angles"]))
    targets = _motor_targets(spec, angles, motors)
    grasp_scale = float(grasp["metres_per_unit"])
    finger_collisions = bool(grasp.get("parameters", {}).get("finger_collisions", False))

    def build(client: int, context: HandContext) -> HandBody:
        if abs(context.metres_per_unit - grasp_scale) > 1e-9 * grasp_scale:
            raise ValueError(f"the grasp was made at {grasp_scale} m per unit, the "
                             f"simulation runs at {context.metres_per_unit}")
        names = list(angles)
        # Bullet's iterative contact solver goes soft when a heavy object rests on light links,
        # so the links get mass_ratio x the object's mass whatever the hand's own
        hand_mass = mass_ratio * context.object_mass
        forces = _motor_forces(spec, names, motors, finger_length, torque_factor, hand_mass, context.object_mass)
        body, indices = load_hand_body(client, spec, finger_length, position=position,
                                       orientation=orientation, total_mass=hand_mass,
                                       finger_collisions=finger_collisions)
        set_joint_angles(client, body, indices, angles)
        _hold_joints(client, body, [indices[name] for name in names], [float(targets[name]) for name in names],
                     forces, position_gain, velocity_gain)
        physics.set_contact_properties(client, body, context.friction)
        return HandBody(body, position.copy(), orientation.copy())

    return build


def _check_builder_options(grasp: dict, finger_length: float | None, motors: str, mass_ratio: float,
                           torque_factor: float) -> float:
    """ValueError for options :func:`articulated_hand_builder` cannot work with; the finger
    length F_l in metres (the grasp's if ``finger_length`` is None)."""
    if finger_length is None:
        finger_length = float(grasp["finger_length"])
    elif abs(finger_length - grasp["finger_length"]) > 1e-12 * finger_length:
        raise ValueError(f"finger_length {finger_length} differs from the grasp's "
                         f"{grasp['finger_length']}")
    if motors not in FINGER_MOTORS:
        raise ValueError(f"motors must be one of {FINGER_MOTORS}, got {motors!r}")
    if mass_ratio <= 0 or torque_factor <= 0:
        raise ValueError(f"mass_ratio and torque_factor must be > 0, got {mass_ratio}, "
                         f"{torque_factor}")
    return finger_length


def _hold_joints(client: int, body: int, joints: list, targets: list, forces: list, position_gain: float,
                 velocity_gain: float) -> None:
    """Drive the body's ``joints`` (PyBullet joint indices) to ``targets`` (rad, or F_l for a
    prismatic joint) with POSITION_CONTROL motors limited to ``forces`` (one per joint), zero
    target velocities and the given gains."""
    p.setJointMotorControlArray(
        body, joints, p.POSITION_CONTROL,
        targetPositions=targets,
        targetVelocities=[0.0] * len(joints), forces=forces,
        positionGains=[position_gain] * len(joints),
        velocityGains=[velocity_gain] * len(joints), physicsClientId=client)


def _motor_targets(spec: HandSpec, angles: dict, motors: str) -> dict:
    """{joint: position target} of the hand's motors: the closed ``angles`` (rad, or F_l for a
    prismatic joint), with ``motors="squeeze"`` each revolute closing joint SQUEEZE_RAD past
    its angle (at most its upper limit)."""
    targets = dict(angles)
    if motors == "squeeze":
        for name in targets:
            joint = spec.joint(name)
            if joint.closes and joint.kind == "revolute":
                targets[name] = min(float(angles[name]) + SQUEEZE_RAD, joint.upper)
    return targets


def _motor_forces(spec: HandSpec, names: list, motors: str, finger_length: float, torque_factor: float,
                  hand_mass: float, object_mass: float) -> list:
    """Each joint's motor limit, in ``names``' order: with ``motors="spec"`` the hand file's
    (N m; N x F_l (m) for a prismatic joint), otherwise ``torque_factor x (hand_mass +
    object_mass) (kg) x GRAVITY x finger_length (m)`` for every joint."""
    if motors == "spec":
        # a prismatic joint's value is in F_l (its axis has length F_l): force x F_l
        return [spec.joint(name).max_torque * (finger_length if spec.joint(name).kind == "prismatic" else 1.0)
                for name in names]
    return [torque_factor * (hand_mass + object_mass) * GRAVITY * finger_length] * len(names)


def hand_from_grasp(grasp: dict, *, motors: str = "rigid", mass_ratio: float = 10.0):
    """What the shake test (geocage.sim.shake.verify_grasp) and the certificate
    (geocage.sim.escape.certify_grasp) take as ``hand`` for a grasp artefact (grasp.json).

    A net of points: ``(centres (k, 3), radii (k,))`` in object units, or None when
    synthesize could not place it (k = 0: nothing holds the object). An articulated hand:
    :func:`articulated_hand_builder` at the closed angles, with ``motors`` and
    ``mass_ratio`` as verify's parameters give them (the certificate holds the hand fixed,
    so they do not matter there).
    """
    if grasp["hand"] == "net":
        spheres = grasp["spheres"]
        if not spheres["centres"]:
            return None
        return np.asarray(spheres["centres"], dtype=np.float64), np.asarray(spheres["radii"], dtype=np.float64)
    return articulated_hand_builder(grasp, motors=motors, mass_ratio=mass_ratio)


def closed_hand_links(grasp: dict) -> dict:
    """The closed articulated hand of a grasp artefact as :class:`geocage.sim.hand.HandSampler`
    samples it (one state: link poses in metres, shapes, joint angles), from a private
    PyBullet world in which nothing is simulated."""
    builder = articulated_hand_builder(grasp)
    with physics.simulation(gravity=0.0) as client:
        body = builder(client, physics.HandContext(grasp["metres_per_unit"], 1.0, 1.0)).body_id
        sampler = HandSampler(client, body, every=1)
        sampler.sample(0)
        return sampler.timeline()
