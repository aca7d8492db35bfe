"""Verify: is the object still caged after random motions of the hand? (paper V-A)

Core function only: :func:`verify_grasp` touches no file; the runner around it
loads the parts and the hand, and stores the result.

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

Two corrections keep the simulated object the size of its parts at every scale:
PyBullet inflates convex hulls by a fixed 1 mm margin (0.02 object units at scale 1),
so the hulls are inset by it first; and its fixed 2 cm contact breaking threshold
(0.4 object units at scale 1, enough to hand the solver every sphere of a net at
every step) is replaced by ``contact_breaking_threshold`` object units.
"""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from geocage import physics
from geocage.physics import HandBuilder, HandContext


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


def _as_builder(hand, mass_ratio: float) -> HandBuilder | None:
    if hand is None or callable(hand):
        return hand
    centres, radii = hand
    return physics.sphere_net_hand(centres, radii, mass_ratio=mass_ratio)


def _pose_list(position: np.ndarray, orientation: np.ndarray) -> dict:
    return {"position": [float(x) for x in position], "quaternion": [float(x) for x in orientation]}


def verify_grasp(parts: Sequence[tuple[np.ndarray, np.ndarray]], hand, metres_per_unit: float,
                 seed: int, *, density: float = 1000.0, friction: float = 1.0,
                 gravity: float = 9.81, time_step: float = 1.0 / 240.0, motions: int = 10,
                 steps_per_motion: int = 100, angle: float = np.pi / 3,
                 angular_speed: float = np.pi, distance_threshold: float = 0.015,
                 floor_depth: float = 2.0, settle_steps: int = 0, hand_mass_ratio: float = 10.0,
                 max_force_factor: float = 1000.0, solver_iterations: int = 50,
                 contact_breaking_threshold: float = 0.02, inset_margin: bool = True,
                 record: bool = False) -> dict:
    """Simulate the caging test for one grasp and report what happened.

    Parameters
    ----------
    parts : list of ((k, 3) float, (m, 3) int)
        Convex parts of the object, object units (bounding radius 1).
    hand : None, ((n, 3) float, (n,) float) or HandBuilder
        None for no hand; a net of spheres as (centres, radii) in object units; or a
        callable ``builder(client, HandContext) -> HandBody`` (see geocage.physics).
    metres_per_unit : float
        Scale of the simulation: metres = object units * metres_per_unit
        (``s * F_l / pi`` for scale s and finger length F_l).
    seed : int
        Seed of the motions.
    density : float
        Object density, kg/m^3.
    friction : float
        Friction coefficient of every body (PyBullet multiplies the two, 1 * 1 = 1).
    gravity : float
        m/s^2, along -z.
    time_step : float
        Simulation step, s.
    motions, steps_per_motion : int
        Number of random rotations and simulation steps per rotation.
    angle : float
        Rotation angle of one motion, rad.
    angular_speed : float
        Angular speed of the hand during a motion, rad/s; angle / angular_speed must
        fit in steps_per_motion * time_step.
    distance_threshold : float
        The object must end within this distance of the hand, m.
    floor_depth : float
        Depth of the floor below the hand's reference point, m; must exceed the radius
        the hand and the object can sweep around that point.
    settle_steps : int
        Steps with the hand held still before the motions.
    hand_mass_ratio : float
        Mass of a sphere-net hand as a multiple of the object's mass.
    max_force_factor : float
        The hand's constraint force limit is this times the weight of hand + object.
    solver_iterations : int
        PyBullet constraint-solver iterations per step.
    contact_breaking_threshold : float
        Object units (scaled to metres with the object): Bullet keeps contact points
        closer than this. PyBullet's fixed 0.02 m would be 0.4 object units at scale 1.
    inset_margin : bool
        Inset the hulls by PyBullet's 1 mm collision margin so the simulated object
        has the parts' true size (see geocage.physics.inset_hull).
    record : bool
        Also return a per-step ``timeline`` (numpy arrays, not JSON).

    Returns
    -------
    dict
        JSON-serialisable except ``timeline``: ``passed``, ``fell``, ``final_distance``
        (m, None without a hand), ``displacement`` (m, of the object's centre of mass in
        the hand's reference frame, start to end; None without a hand),
        ``contact_steps``, ``steps``, ``initial_distance`` (m, negative = the hand
        starts inside the object's hulls), ``object_mass`` (kg), ``hand_mass`` (kg),
        ``object_pose`` and ``hand_pose`` at the end (``{"position", "quaternion"}``:
        object frame = bounding-sphere centre and object axes; hand = its reference
        frame), ``hand_initial_pose``, ``wall_time`` (s).
        ``timeline`` (record=True): ``time`` (T,), ``hand_position`` (T, 3),
        ``hand_quaternion`` (T, 4), ``object_position`` (T, 3), ``object_quaternion``
        (T, 4), ``contact`` (T,) bool, for T = steps + 1 states (the first is the start).
    """
    if metres_per_unit <= 0:
        raise ValueError(f"metres_per_unit must be > 0, got {metres_per_unit}")
    if distance_threshold < 0 or floor_depth <= 0:
        raise ValueError(f"distance_threshold must be >= 0 and floor_depth > 0, "
                         f"got {distance_threshold}, {floor_depth}")
    started = time.perf_counter()
    builder = _as_builder(hand, hand_mass_ratio)
    schedule, _ = rotation_schedule(seed, motions=motions, steps_per_motion=steps_per_motion,
                                    angle=angle, angular_speed=angular_speed, time_step=time_step)
    total_steps = settle_steps + len(schedule)

    with physics.simulation(gravity=gravity, time_step=time_step,
                            solver_iterations=solver_iterations,
                            contact_breaking_threshold=contact_breaking_threshold * metres_per_unit,
                            ) as client:
        obj = physics.create_convex_body(client, parts, metres_per_unit=metres_per_unit,
                                         density=density, friction=friction,
                                         inset_margin=inset_margin)
        hand_mass = 0.0
        if builder is not None:
            built = builder(client, HandContext(metres_per_unit, obj.mass, friction))
            hand_id = built.body_id
            reference_position = np.asarray(built.reference_position, dtype=np.float64)
            reference_orientation = np.asarray(built.reference_orientation, dtype=np.float64)
            hand_mass = _total_mass(client, hand_id)
            max_force = max_force_factor * (hand_mass + obj.mass) * max(gravity, 1.0)
            constraint = physics.hold_body(client, hand_id, reference_position,
                                           reference_orientation, max_force)
            local_reference = physics.frame_pose_in_body(client, hand_id, reference_position,
                                                         reference_orientation)
            sweep = _sweep_radius(client, [hand_id, obj.body_id], reference_position)
            initial_distance = physics.closest_distance(client, hand_id, obj.body_id,
                                                        max(distance_threshold, 1e-3))
        else:
            hand_id = None
            reference_position = physics.object_frame_pose(client, obj)[0]  # origin
            reference_orientation = np.array([0.0, 0.0, 0.0, 1.0])
            sweep = _sweep_radius(client, [obj.body_id], reference_position)
            initial_distance = None
        if floor_depth <= sweep:
            raise ValueError(f"floor_depth {floor_depth} m must exceed the radius {sweep:.4g} m "
                             f"that hand and object sweep around the hand's reference point")
        floor = physics.create_floor(client, reference_position[2] - floor_depth, friction)

        def hand_reference_pose():
            if hand_id is None:
                return reference_position, reference_orientation
            return physics.frame_pose_in_world(client, hand_id, *local_reference)

        def com_in_hand(hand_position, hand_orientation):
            com = physics.body_pose(client, obj.body_id)[0]
            return Rotation.from_quat(hand_orientation).inv().apply(com - hand_position)

        start_hand = hand_reference_pose()
        start_relative = com_in_hand(*start_hand)
        if record:
            timeline = _Timeline(total_steps + 1)
            timeline.add(0.0, start_hand, physics.object_frame_pose(client, obj), False)

        start_rotation = Rotation.from_quat(reference_orientation)
        targets = [reference_orientation] * settle_steps + list(
            (Rotation.from_quat(schedule) * start_rotation).as_quat())
        # "touching": a contact point closer than 0.1 % of the bounding radius
        touch_tolerance = 1e-3 * metres_per_unit
        contact_steps = 0
        fell = False
        for index, target in enumerate(targets):
            if hand_id is not None:
                physics.move_hold(client, constraint, reference_position, target, max_force)
            physics.step(client)
            touching = hand_id is not None and physics.in_contact(client, hand_id, obj.body_id,
                                                                   touch_tolerance)
            contact_steps += int(touching)
            fell = fell or physics.in_contact(client, obj.body_id, floor, touch_tolerance)
            if record:
                timeline.add((index + 1) * time_step, hand_reference_pose(),
                             physics.object_frame_pose(client, obj), touching)

        end_hand = hand_reference_pose()
        end_object = physics.object_frame_pose(client, obj)
        if hand_id is not None:
            final_distance = physics.closest_distance(client, hand_id, obj.body_id,
                                                      max(2.0 * distance_threshold, 1e-3))
            displacement = float(np.linalg.norm(com_in_hand(*end_hand) - start_relative))
        else:
            final_distance = None
            displacement = None

    passed = bool(final_distance is not None and final_distance <= distance_threshold and not fell)
    result = {
        "passed": passed,
        "fell": bool(fell),
        "final_distance": final_distance,
        "displacement": displacement,
        "initial_distance": initial_distance,
        "contact_steps": int(contact_steps),
        "steps": int(total_steps),
        "object_mass": float(obj.mass),
        "hand_mass": float(hand_mass),
        "object_pose": _pose_list(*end_object),
        "hand_pose": _pose_list(*end_hand),
        "hand_initial_pose": _pose_list(*start_hand),
        "wall_time": time.perf_counter() - started,
    }
    if record:
        result["timeline"] = timeline.arrays()
    return result


def _total_mass(client: int, body: int) -> float:
    import pybullet as p

    links = range(-1, p.getNumJoints(body, physicsClientId=client))
    return float(sum(p.getDynamicsInfo(body, link, physicsClientId=client)[0] for link in links))


def _sweep_radius(client: int, bodies: list[int], centre: np.ndarray) -> float:
    """Largest distance from ``centre`` to a corner of the bodies' bounding boxes."""
    corners = []
    for body in bodies:
        low, high = physics.aabb(client, body)
        corners.append(np.array(np.meshgrid(*zip(low, high))).reshape(3, -1).T)
    return float(np.linalg.norm(np.concatenate(corners) - centre, axis=1).max())


class _Timeline:
    def __init__(self, capacity: int):
        self.time = np.zeros(capacity)
        self.hand = np.zeros((capacity, 7))
        self.object = np.zeros((capacity, 7))
        self.contact = np.zeros(capacity, dtype=bool)
        self.count = 0

    def add(self, t, hand_pose, object_pose, contact) -> None:
        i = self.count
        self.time[i] = t
        self.hand[i, :3], self.hand[i, 3:] = hand_pose
        self.object[i, :3], self.object[i, 3:] = object_pose
        self.contact[i] = contact
        self.count += 1

    def arrays(self) -> dict:
        n = self.count
        return {"time": self.time[:n], "hand_position": self.hand[:n, :3],
                "hand_quaternion": self.hand[:n, 3:], "object_position": self.object[:n, :3],
                "object_quaternion": self.object[:n, 3:], "contact": self.contact[:n]}


# --------------------------------------------------------------------------- runner
SOURCES = ("geocage/physics.py", "geocage/recording.py", "stages/decompose.py", "geocage/hands.py",
           "geocage/grasping.py", "geocage/closing.py", "data/hands/hexapus.yaml", "data/hands/two_finger.yaml",
           "data/hands/schunk_sdh.yaml", "data/hands/anthropomorphic.yaml")
LIBRARIES = ("pybullet", "numpy", "scipy")
RESULT_LABELS = ("object", "scale", "sample", "hand", "cage")


def hand_of(grasp: dict, params: dict):
    """What verify_grasp takes as ``hand`` for a grasp artefact."""
    if grasp["hand"] == "net":
        spheres = grasp["spheres"]
        return np.asarray(spheres["centres"], dtype=np.float64), np.asarray(spheres["radii"], dtype=np.float64)
    from geocage.grasping import articulated_hand_builder

    return articulated_hand_builder(grasp, motors=params["finger_motors"], mass_ratio=params["hand_mass_ratio"])


def run(ctx) -> dict:
    import json

    from geocage import recording
    from stages.decompose import load_parts

    grasp = json.loads((ctx.inputs["grasp"] / "grasp.json").read_text())
    parts = load_parts(ctx.inputs["parts"] / "parts.npz")
    options = {k: v for k, v in ctx.params.items() if k not in ("seed", "scale", "finger_length", "finger_motors")}
    result = verify_grasp(parts, hand_of(grasp, ctx.params), grasp["metres_per_unit"], ctx.params["seed"],
                          record=True, **options)
    timeline = result.pop("timeline")
    simulation_time = result.pop("wall_time", None)  # in meta.json only: result.json stays deterministic
    record = {**{k: ctx.label[k] for k in RESULT_LABELS}, "seed": ctx.params["seed"], **result}
    with open(ctx.out / "result.json", "w") as handle:
        json.dump(record, handle, indent=1, sort_keys=True)

    rr = recording.rr
    base = ctx.entity
    mpu = grasp["metres_per_unit"]
    steps = np.arange(len(timeline["time"]))
    index = [rr.TimeColumn("sim_step", sequence=steps)]
    ctx.rec.send_columns(f"{base}/object", indexes=index, columns=rr.Transform3D.columns(
        translation=timeline["object_position"], quaternion=timeline["object_quaternion"]))
    ctx.rec.send_columns(f"{base}/hand", indexes=index, columns=rr.Transform3D.columns(
        translation=timeline["hand_position"], quaternion=timeline["hand_quaternion"]))
    offsets = np.cumsum([0] + [len(v) for v, _ in parts])[:-1]  # one mesh: one chunk per task, not per part
    recording.log_mesh(ctx.rec, f"{base}/object/parts", np.concatenate([v for v, _ in parts]) * mpu,
                       np.concatenate([f + o for (_, f), o in zip(parts, offsets)]), color=(170, 170, 190))
    if grasp["hand"] == "net":
        centres, radii = hand_of(grasp, ctx.params)
        start = timeline["hand_position"][0]
        from scipy.spatial.transform import Rotation

        local = Rotation.from_quat(timeline["hand_quaternion"][0]).inv().apply(centres * mpu - start)
        ctx.rec.log(f"{base}/hand/net", rr.Points3D(local.astype(np.float32), radii=(radii * mpu).astype(np.float32),
                                                    colors=[(60, 90, 220)]), static=True)
    recording.log_text(ctx.rec, f"{base}/result", f"passed: **{record['passed']}**, fell: {record['fell']}, "
                       f"final distance {record['final_distance']}, contact steps {record['contact_steps']}")
    return {"passed": record["passed"], "fell": record["fell"], "final_distance": record["final_distance"],
            "contact_steps": record["contact_steps"], "simulation_wall_time": simulation_time}
