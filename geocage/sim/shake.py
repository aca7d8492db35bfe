"""The shake test: is the object still in the hand after random motions? (paper V-A)

The core of the verify stage: convex parts and a hand in, a result dict out; it reads and
writes no artefact (an articulated hand's builder, geocage.grasp.closed, writes the hand's
URDF to a temporary folder to load it).

Set-up (metres, z up, gravity -z; the world frame is the object frame scaled by
``metres_per_unit``, so the grasp is tested in the orientation the object was given):

* the object: one dynamic rigid body made of its convex parts, mass = volume x
  ``density``, exact inertia of the union of the parts;
* the hand: built by a hand builder (a net of spheres by default), a dynamic body held
  at its reference frame by a fixed constraint with a large maximum force;
* a static floor ``floor_depth`` below the hand's reference point;
* friction coefficient ``friction`` (1, as in the paper) on every body, no restitution.

Run: ``settle_steps`` steps with the hand still (0 by default: the net starts at a
small clearance, and the first motion's steps already show whether gravity pulls the
object out), then ``motions`` consecutive rotations of the hand about its reference
point, ``steps_per_motion`` steps each. A motion turns the hand by ``angle`` about an
axis drawn uniformly on the unit sphere, at constant angular velocity
``angular_speed``, and holds it still for the rest of the motion's steps. Every
random number comes from ``np.random.default_rng(seed)``, so a (task, seed) replays
exactly.

Pass / fail: the grasp passes if, after the last step, the distance between the hand
and the object is at most ``distance_threshold`` (PyBullet closest points, metres)
and the object has not touched the floor at any step. Otherwise it fails ("fell"
when it touched the floor). Without a hand there is nothing to hold the object:
it falls and fails. "Touching" (for ``fell`` and ``contact_steps``) means a contact
point at a distance of at most 0.001 object units; Bullet also reports points that
are near but apart, and those do not count.

Stopping once the verdict is known (``stop="decided"``, the default; ``stop="end"``
simulates every step, as the paper does). Both give the same ``passed``:

* **floor**: the object touched the floor; it has failed, whatever happens next.
* **reach**: the object is below the hand's reach for good. Every point of the hand
  lies within ``R`` of its reference point ``c`` in any joint configuration
  (:func:`geocage.sim.hand.hand_reach`: rigid links on revolute, prismatic or fixed
  joints, so a link's points keep their distance to its joint, a prismatic joint adding
  its travel), and every point of the object within ``rho`` of its centre of mass
  ``q`` (its bounding box at the start). Until it touches
  something, the object flies freely under gravity (Bullet's damping only slows it),
  so its top never rises above ``q_z + rho + max(v_z, 0)^2 / (2 g)``. If that is below
  ``c_z - R - 2 * distance_threshold``, the object can never touch the hand again: it
  reaches the floor (fails) or, if the run ends first, ends more than the distance
  threshold away from the hand (fails). The second ``distance_threshold`` allows for
  the hold letting the reference point drift from its target (the benchmark
  ``benchmarks/bench_verify.py`` reports the largest drift it saw). Without a hand,
  only the floor decides.

Two corrections keep the simulated object the size of its parts at every scale:
PyBullet inflates convex hulls by a fixed 1 mm margin (0.02 object units at scale 1),
so the hulls are inset by it first; and its fixed 2 cm contact breaking threshold
(0.4 object units at scale 1, enough to hand the solver every sphere of a net at
every step) is replaced by ``contact_breaking_threshold`` object units.

Timeline (``verify_grasp(..., record=True)``): numpy arrays over T = steps + 1 states (the
first is the start): ``time`` (T,), ``hand_position`` (T, 3), ``hand_quaternion`` (T, 4),
``object_position`` (T, 3), ``object_quaternion`` (T, 4), ``contact`` (T,) bool,
``distance`` (T,) m (the nearest hand-object contact point Bullet keeps, NaN beyond its
contact breaking threshold); ``hand_samples`` (None without an articulated hand):
``steps`` (S,) state indices, ``link_names`` (L,), ``link_position`` (S, L, 3),
``link_quaternion`` (S, L, 4) of the URDF link frames (the base first), ``joint_names``
(J,), ``joint_angles`` (S, J) rad, ``shapes``: the visual shapes per link. The hand's
links are read-only queries at every ``record_every``-th state, the start and the last.
"""

from __future__ import annotations

import time
from typing import NamedTuple, Sequence

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from geocage.sim import physics
from geocage.sim.hand import HandSampler, as_hand_builder, corner_distance, hand_reach
from geocage.sim.physics import ConvexBody, HandBuilder, HandContext

STOP_MODES = ("decided", "end")
RECORD_EVERY = 10  # with record=True, a hand's links are sampled at every this many steps

__all__ = ["STOP_MODES", "Scene", "as_hand_builder", "build_scene", "hand_reach", "rotation_schedule", "verify_grasp"]


def rotation_schedule(seed: int, *, motions: int = 10, steps_per_motion: int = 100,
                      angle: float = np.pi / 3, angular_speed: float = np.pi,
                      time_step: float = 1.0 / 240.0) -> tuple[np.ndarray, np.ndarray]:
    """Target orientations of the hand, one per simulation step.

    Returns
    -------
    orientations : (motions * steps_per_motion, 4) float
        Orientation (xyzw) of the hand's reference frame relative to its initial
        orientation, applied in the world frame, after each step.
    axes : (motions, 3) float
        Rotation axis of each motion (uniform on the unit sphere).
    """
    duration = steps_per_motion * time_step
    if angle < 0 or angular_speed <= 0:
        raise ValueError(f"angle must be >= 0 and angular_speed > 0, got {angle}, {angular_speed}")
    if angle / angular_speed > duration + 1e-12:
        raise ValueError(
            f"a motion of angle {angle:.4g} rad at {angular_speed:.4g} rad/s lasts "
            f"{angle / angular_speed:.4g} s, longer than steps_per_motion * time_step = {duration:.4g} s")
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(motions, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    times = np.arange(1, steps_per_motion + 1) * time_step
    angles = np.minimum(angular_speed * times, angle)  # (steps_per_motion,)
    current = Rotation.identity()
    out = []
    for axis in axes:
        motion = Rotation.from_rotvec(angles[:, None] * axis[None, :]) * current
        out.append(motion.as_quat())
        current = motion[-1]
    return np.concatenate(out, axis=0) if out else np.zeros((0, 4)), axes


# ----------------------------------------------------------------------------- scene


class Scene(NamedTuple):
    """The bodies of one shake test, as :func:`build_scene` made them."""

    client: int
    obj: ConvexBody
    floor: int
    floor_height: float  # m, z of the floor plane
    hand: int | None  # body id, None without a hand
    constraint: int | None  # the hold on the hand's reference frame
    reference_position: np.ndarray  # (3,) world, m: the point the hand turns about
    reference_orientation: np.ndarray  # (4,) xyzw
    local_reference: tuple[np.ndarray, np.ndarray] | None  # reference frame in the hand's base frame
    max_force: float  # N, of the hold
    hand_mass: float  # kg
    hand_reach: float  # m, bound on |hand point - reference point| (inf: no bound; 0: no hand)
    object_radius: float  # m, bound on |object point - its centre of mass|
    initial_distance: float | None  # m, hand to object at the start (negative: overlapping)


def build_scene(client: int, parts: Sequence[tuple[np.ndarray, np.ndarray]], builder: HandBuilder | None,
                metres_per_unit: float, *, density: float, friction: float, gravity: float,
                floor_depth: float, distance_threshold: float, max_force_factor: float,
                inset_margin: bool) -> Scene:
    """Create the object, the held hand and the floor in a world opened by
    :func:`geocage.sim.physics.simulation`."""
    obj = physics.create_convex_body(client, parts, metres_per_unit=metres_per_unit,
                                     density=density, friction=friction, inset_margin=inset_margin)
    com = physics.body_pose(client, obj.body_id)[0]
    object_radius = corner_distance(*physics.aabb(client, obj.body_id), com)
    if builder is not None:
        built = builder(client, HandContext(metres_per_unit, obj.mass, friction))
        hand = built.body_id
        reference_position = np.asarray(built.reference_position, dtype=np.float64)
        reference_orientation = np.asarray(built.reference_orientation, dtype=np.float64)
        hand_mass = physics.total_mass(client, hand)
        max_force = max_force_factor * (hand_mass + obj.mass) * max(gravity, 1.0)
        constraint = physics.hold_body(client, hand, reference_position, reference_orientation, max_force)
        local_reference = physics.frame_pose_in_body(client, hand, reference_position, reference_orientation)
        sweep = _sweep_radius(client, [hand, obj.body_id], reference_position)
        reach = hand_reach(client, hand, reference_position)
        initial_distance = physics.closest_distance(client, hand, obj.body_id, max(distance_threshold, 1e-3))
    else:
        hand = constraint = local_reference = None
        reference_position = physics.object_frame_pose(client, obj)[0]  # origin
        reference_orientation = np.array([0.0, 0.0, 0.0, 1.0])
        hand_mass = max_force = reach = 0.0
        sweep = _sweep_radius(client, [obj.body_id], reference_position)
        initial_distance = None
    if floor_depth <= sweep:
        raise ValueError(f"floor_depth {floor_depth} m must exceed the radius {sweep:.4g} m "
                         f"that hand and object sweep around the hand's reference point")
    floor_height = float(reference_position[2] - floor_depth)
    floor = physics.create_floor(client, floor_height, friction)
    return Scene(client, obj, floor, floor_height, hand, constraint, reference_position, reference_orientation,
                 local_reference, float(max_force), float(hand_mass), float(reach), object_radius,
                 initial_distance)


# ---------------------------------------------------------------------------- the test


def _pose_list(position: np.ndarray, orientation: np.ndarray) -> dict:
    return {"position": [float(x) for x in position], "quaternion": [float(x) for x in orientation]}


def verify_grasp(parts: Sequence[tuple[np.ndarray, np.ndarray]], hand, metres_per_unit: float, seed: int, *,
                 density: float = 1000.0, friction: float = 1.0, gravity: float = 9.81,
                 time_step: float = 1.0 / 240.0, motions: int = 10, steps_per_motion: int = 100,
                 angle: float = np.pi / 3, angular_speed: float = np.pi, distance_threshold: float = 0.015,
                 floor_depth: float = 2.0, settle_steps: int = 0, hand_mass_ratio: float = 10.0,
                 max_force_factor: float = 1000.0, solver_iterations: int = 50,
                 contact_breaking_threshold: float = 0.02, inset_margin: bool = True, stop: str = "decided",
                 record: bool = False, record_every: int = RECORD_EVERY) -> dict:
    """Simulate the caging test for one grasp and report what happened.

    Parameters
    ----------
    parts : list of ((k, 3) float, (m, 3) int)
        Convex parts of the object, object units (bounding radius 1).
    hand : None, ((n, 3) float, (n,) float) or HandBuilder
        None for no hand; a net of spheres as (centres, radii) in object units; or a callable
        ``builder(client, HandContext) -> HandBody`` (see geocage.sim.physics).
    metres_per_unit : float
        Scale: metres = object units * metres_per_unit (``s * F_l / pi`` for scale s, finger length F_l).
    seed : int
        Seed of the motions.
    density, friction, gravity, time_step : float
        Object density, kg/m^3; friction coefficient of every body (PyBullet multiplies the
        two, 1 * 1 = 1); gravity, m/s^2, along -z; simulation step, s.
    motions, steps_per_motion, settle_steps, solver_iterations : int
        Random rotations, simulation steps per rotation, steps with the hand held still before
        them; PyBullet constraint-solver iterations per step.
    angle, angular_speed : float
        Rotation angle of one motion, rad, and the hand's angular speed during it, rad/s;
        angle / angular_speed must fit in steps_per_motion * time_step.
    distance_threshold, floor_depth : float
        The object must end within distance_threshold of the hand, m. The floor lies floor_depth
        below the hand's reference point, m, more than the radius hand and object can sweep about it.
    hand_mass_ratio, max_force_factor : float
        Mass of a sphere-net hand as a multiple of the object's mass; the hand's constraint
        force limit as a multiple of the weight of hand + object.
    contact_breaking_threshold, inset_margin : float, bool
        Bullet keeps contact points closer than this many object units (its fixed 0.02 m would
        be 0.4 object units at scale 1); inset the hulls by PyBullet's 1 mm collision margin so
        the simulated object has the parts' true size (geocage.sim.physics.inset_hull).
    stop : {"decided", "end"}
        ``decided``: stop at the step the verdict is known (module docstring; same ``passed``); ``end``: every step.
    record, record_every : bool, int
        Also return a per-step ``timeline`` (module docstring); its ``hand_samples`` hold the
        hand's link poses and joint angles every record_every steps (and the start and last step).

    Returns
    -------
    dict
        JSON-serialisable except ``timeline``: ``passed``, ``fell``, ``final_distance`` (m, None
        without a hand), ``displacement`` (m, of the object's centre of mass in the hand's reference
        frame, start to end; None without a hand), ``contact_steps``, ``steps`` (simulated),
        ``scheduled_steps`` (settle + motions), ``decided_by`` ("floor", "reach" or "end": why the
        simulation stopped), ``initial_distance`` (m, negative = the hand starts inside the object's
        hulls), ``object_mass`` (kg), ``hand_mass`` (kg), ``object_pose`` and ``hand_pose`` at the end
        (``{"position", "quaternion"}``: object frame = bounding-sphere centre and object axes; hand =
        its reference frame), ``hand_initial_pose``, ``wall_time`` (s).
    """
    _check_options(metres_per_unit, distance_threshold, floor_depth, stop)
    started = time.perf_counter()
    builder = as_hand_builder(hand, hand_mass_ratio)
    schedule, _ = rotation_schedule(seed, motions=motions, steps_per_motion=steps_per_motion,
                                    angle=angle, angular_speed=angular_speed, time_step=time_step)
    with physics.simulation(gravity=gravity, time_step=time_step, solver_iterations=solver_iterations,
                            contact_breaking_threshold=contact_breaking_threshold * metres_per_unit) as client:
        scene = build_scene(client, parts, builder, metres_per_unit, density=density, friction=friction,
                            gravity=gravity, floor_depth=floor_depth, distance_threshold=distance_threshold,
                            max_force_factor=max_force_factor, inset_margin=inset_margin)
        sampler = _hand_sampler(scene, record, record_every)
        run = _shake(scene, schedule, settle_steps, gravity=gravity,
                     touch_tolerance=1e-3 * metres_per_unit,  # "touching": within 0.1 % of the radius
                     reach_margin=2.0 * distance_threshold, stop=stop, sampler=sampler)
        end = _end_state(scene, run, distance_threshold)
    result = _result(scene, run, end, distance_threshold, settle_steps + len(schedule), started)
    if record:
        result["timeline"] = _timeline(run, end, time_step, sampler)
    return result


def _check_options(metres_per_unit: float, distance_threshold: float, floor_depth: float, stop: str) -> None:
    """Raise ValueError for a scale, threshold, floor depth or stop mode verify_grasp cannot use."""
    if metres_per_unit <= 0:
        raise ValueError(f"metres_per_unit must be > 0, got {metres_per_unit}")
    if distance_threshold < 0 or floor_depth <= 0:
        raise ValueError(f"distance_threshold must be >= 0 and floor_depth > 0, "
                         f"got {distance_threshold}, {floor_depth}")
    if stop not in STOP_MODES:
        raise ValueError(f"stop must be one of {STOP_MODES}, got {stop!r}")


def _hand_sampler(scene: Scene, record: bool, every: int) -> HandSampler | None:
    """A sampler of the hand's links every ``every`` steps when recording an articulated hand, else None."""
    articulated = scene.hand is not None and p.getNumJoints(scene.hand, physicsClientId=scene.client) > 0
    return HandSampler(scene.client, scene.hand, every) if record and articulated else None


class _End(NamedTuple):
    """The shake test's poses over the run and its state at the end (metres)."""

    hand_poses: tuple[np.ndarray, np.ndarray]  # (T, 3), (T, 4) xyzw of the hand's reference frame
    object_poses: tuple[np.ndarray, np.ndarray]  # (T, 3), (T, 4) xyzw of the object frame
    final_distance: float | None  # hand to object after the last step, None without a hand
    displacement: float | None  # of the centre of mass in the hand's reference frame, start to end


def _end_state(scene: Scene, run: "_Run", distance_threshold: float) -> _End:
    """The reference-frame and object-frame poses of the run and, with a hand, the final
    hand-object distance (queried up to 2 x ``distance_threshold``, at least 1 mm) and the
    displacement; the world must still be open."""
    hand_poses = _reference_poses(scene, run.hand_base)
    object_poses = _object_frame_poses(scene.obj, run.object_base)
    if scene.hand is not None:
        final_distance = physics.closest_distance(scene.client, scene.hand, scene.obj.body_id,
                                                  max(2.0 * distance_threshold, 1e-3))
        relative = _com_in_hand(run.object_base[[0, -1], :3], hand_poses[0][[0, -1]],
                                hand_poses[1][[0, -1]])
        displacement = float(np.linalg.norm(relative[1] - relative[0]))
    else:
        final_distance = None
        displacement = None
    return _End(hand_poses, object_poses, final_distance, displacement)


def _result(scene: Scene, run: "_Run", end: _End, distance_threshold: float, total_steps: int,
            started: float) -> dict:
    """verify_grasp's result without the timeline (keys in its docstring); ``started`` is
    the time.perf_counter() the test began at."""
    hand_poses, object_poses = end.hand_poses, end.object_poses
    end_hand = hand_poses[0][-1], hand_poses[1][-1]
    end_object = object_poses[0][-1], object_poses[1][-1]
    final_distance = end.final_distance
    passed = bool(final_distance is not None and final_distance <= distance_threshold and not run.fell)
    return {
        "passed": passed,
        "fell": bool(run.fell),
        "final_distance": final_distance,
        "displacement": end.displacement,
        "initial_distance": scene.initial_distance,
        "contact_steps": int(run.contact.sum()),
        "steps": int(run.steps),
        "scheduled_steps": int(total_steps),
        "decided_by": run.decided_by,
        "object_mass": float(scene.obj.mass),
        "hand_mass": float(scene.hand_mass),
        "object_pose": _pose_list(*end_object),
        "hand_pose": _pose_list(*end_hand),
        "hand_initial_pose": _pose_list(hand_poses[0][0], hand_poses[1][0]),
        "wall_time": time.perf_counter() - started,
    }


def _timeline(run: "_Run", end: _End, time_step: float, sampler: HandSampler | None) -> dict:
    """verify_grasp's per-step ``timeline`` (module docstring) of T = run.steps + 1 states."""
    return {
        "time": np.arange(run.steps + 1) * time_step,
        "hand_position": end.hand_poses[0], "hand_quaternion": end.hand_poses[1],
        "object_position": end.object_poses[0], "object_quaternion": end.object_poses[1],
        "contact": np.concatenate([[False], run.contact]),
        # the nearest contact point Bullet keeps (up to its contact breaking threshold); nan beyond
        "distance": np.concatenate([[np.nan], np.where(np.isfinite(run.gap), run.gap, np.nan)]),
        "hand_samples": sampler.timeline() if sampler is not None else None,
    }


class _Run(NamedTuple):
    steps: int
    fell: bool
    decided_by: str
    contact: np.ndarray  # (steps,) bool: hand and object touching after each step
    object_base: np.ndarray  # (steps + 1, 7): position, xyzw of the object's base frame
    hand_base: np.ndarray | None  # (steps + 1, 7) of the hand's base, None without a hand
    gap: np.ndarray  # (steps,) m: nearest hand-object contact point after each step, inf if none


def _shake(scene: Scene, schedule: np.ndarray, settle_steps: int, *, gravity: float,
           touch_tolerance: float, reach_margin: float, stop: str, sampler: "HandSampler | None" = None) -> _Run:
    """Step the scene through the settle steps and the motions. Per step: move the hold
    (only when its target changes), one step, the two base poses, the hand-object
    contacts, and the floor's only when the object's bounding sphere is near it."""
    client, obj, hand = scene.client, scene.obj.body_id, scene.hand
    total = settle_steps + len(schedule)
    start_rotation = Rotation.from_quat(scene.reference_orientation)
    targets = np.concatenate([np.tile(scene.reference_orientation, (settle_steps, 1)),
                              (Rotation.from_quat(schedule) * start_rotation).as_quat()
                              if len(schedule) else np.zeros((0, 4))])
    object_base = np.empty((total + 1, 7))
    hand_base = np.empty((total + 1, 7)) if hand is not None else None
    contact = np.zeros(total, dtype=bool)
    gap = np.full(total, np.inf)  # nearest contact point of hand and object after each step (inf: none)
    position, orientation = p.getBasePositionAndOrientation(obj, physicsClientId=client)
    object_base[0] = (*position, *orientation)
    if hand is not None:
        position, orientation = p.getBasePositionAndOrientation(hand, physicsClientId=client)
        hand_base[0] = (*position, *orientation)
    floor_near = scene.floor_height + touch_tolerance + scene.object_radius  # object's centre below this: ask Bullet
    reach_floor = scene.reference_position[2] - scene.hand_reach - reach_margin - scene.object_radius
    decide = stop == "decided"
    reference = scene.reference_position.tolist()
    # the hold is moved only when its target changes (not while a motion holds still)
    moves = np.ones(total, dtype=bool)
    moves[1:] = np.any(targets[1:] != targets[:-1], axis=1)
    fell = False
    decided_by = "end"
    steps = total
    if sampler is not None:
        sampler.sample(0)
    for index in range(total):
        if hand is not None and moves[index]:
            p.changeConstraint(scene.constraint, jointChildPivot=reference,
                               jointChildFrameOrientation=targets[index].tolist(),
                               maxForce=scene.max_force, physicsClientId=client)
        p.stepSimulation(physicsClientId=client)
        position, orientation = p.getBasePositionAndOrientation(obj, physicsClientId=client)
        object_base[index + 1] = (*position, *orientation)
        if hand is not None:
            hand_position, hand_orientation = p.getBasePositionAndOrientation(hand, physicsClientId=client)
            hand_base[index + 1] = (*hand_position, *hand_orientation)
            gap[index] = _contact_distance(client, hand, obj)
            contact[index] = gap[index] <= touch_tolerance  # as physics.in_contact, from the same query
        if not fell and position[2] <= floor_near:
            fell = physics.in_contact(client, obj, scene.floor, touch_tolerance)
        if sampler is not None and (index + 1) % sampler.every == 0:
            sampler.sample(index + 1)
        if not decide:
            continue
        if fell:
            steps, decided_by = index + 1, "floor"
            break
        if hand is not None and position[2] < reach_floor and _stays_below(
                client, obj, position[2], reach_floor, gravity):
            steps, decided_by = index + 1, "reach"
            break
    if sampler is not None and steps % sampler.every:
        sampler.sample(steps)  # the last state, whatever the step
    return _Run(steps, fell, decided_by, contact[:steps], object_base[:steps + 1],
                None if hand_base is None else hand_base[:steps + 1], gap[:steps])


def _contact_distance(client: int, body_a: int, body_b: int) -> float:
    """Smallest distance (m) among the contact points Bullet keeps for two bodies after a
    step (it keeps points up to the contact breaking threshold apart); inf when none."""
    points = p.getContactPoints(bodyA=body_a, bodyB=body_b, physicsClientId=client)
    return min((point[8] for point in points), default=np.inf)


def _stays_below(client: int, body: int, z: float, ceiling: float, gravity: float) -> bool:
    """True if a body in free flight at height ``z`` (its centre) never rises to ``ceiling``."""
    vz = p.getBaseVelocity(body, physicsClientId=client)[0][2]
    if vz <= 0.0:
        return True
    if gravity <= 0.0:
        return False
    return z + vz * vz / (2.0 * gravity) < ceiling


def _reference_poses(scene: Scene, hand_base: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(T, 3) positions and (T, 4) xyzw of the hand's reference frame from its base poses
    (the fixed reference pose without a hand)."""
    if hand_base is None or scene.local_reference is None:
        count = 1 if hand_base is None else len(hand_base)
        return (np.tile(scene.reference_position, (count, 1)), np.tile(scene.reference_orientation, (count, 1)))
    base = Rotation.from_quat(hand_base[:, 3:])
    local_position, local_orientation = scene.local_reference
    positions = hand_base[:, :3] + base.apply(local_position)
    return positions, (base * Rotation.from_quat(local_orientation)).as_quat()


def _object_frame_poses(body: ConvexBody, object_base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`geocage.sim.physics.object_frame_pose` over (T, 7) base poses."""
    world_object = Rotation.from_quat(object_base[:, 3:]) * Rotation.from_matrix(body.principal_axes).inv()
    return object_base[:, :3] - world_object.apply(body.center_of_mass), world_object.as_quat()


def _com_in_hand(com: np.ndarray, hand_position: np.ndarray, hand_orientation: np.ndarray) -> np.ndarray:
    """(T, 3) object centres of mass in the hand's reference frame."""
    return Rotation.from_quat(hand_orientation).inv().apply(com - hand_position)


def _sweep_radius(client: int, bodies: list[int], centre: np.ndarray) -> float:
    """Largest distance from ``centre`` to a corner of the bodies' bounding boxes."""
    return max(corner_distance(*physics.aabb(client, body), centre) for body in bodies)
