"""Place an articulated hand on a geodesic ball and close it (paper Section IV-D).

"The hand base is first placed at a certain distance from p along the surface normal
direction. A suitable preshape is then adopted and the hand base orientation is set
to be parallel to the surface and, for the circle caging case, the main axis along
the stretched fingers is aligned orthogonal to the main axis of G_r(p). [...] Next,
we gradually move the palm towards the surface until the distance to the surface
reaches a small threshold, varying with the object size. In the final phase, we
perform a standard autoclose procedure: we move the finger segments (starting from
those closest to the palm) towards the object until the distance between each
segment and the object is smaller than a fixed threshold value."

The hand's contact surface stands for the geodesic ball, so the hand is placed on the
*ball*, not on its centre vertex (``placement: ball``; ``point``, the approach line
through p, is what this project did before and what the paper's first sentence says):

* Approach line.  S2: through the ball's centre of mass Z_r(p), along the outward
  surface normal n at p (at scale 1, where a ball covers the object, Z is the object's
  centre and the hand comes down on the middle of the object). S1: through the centre
  of the ring P_r(p) (the mean of its crossing points, on Pi; Z_r(p) for an open path,
  and a ring round a handle is not centred on Z), along n projected onto the ring's
  plane Pi (normal A_r(p)), so the approach stays in Pi.
* Hand frame (geocage.hands.spec): z = -d (the palm faces the object, d the approach
  direction), x = A x d / |A x d| (the stretched fingers across the ball's major axis;
  for S1 the fingers then close in the hand's x-z plane, which is Pi: the finger plane
  contains the ring P_r(p)); y = z x x. A world axis replaces A where A is parallel to d.
* Roll: if the approach cannot bring the palm to its clearance (a finger blocks even
  fully open), it is retried with the hand rolled about the approach line by
  ROLL_ANGLES_DEG in turn; the attempt that got the palm closest is kept, and the
  attempt count is recorded.
* Approach and autoclose: geocage/grasp/closing.py (``approach: palm``, ``autoclose: wrap`` by
  default; ``any_link`` and ``staged`` are this project's earlier versions).

Frames and units: the world frame is the object frame scaled by ``metres_per_unit``;
hand sizes scale with ``finger_length`` (metres). Distances are PyBullet's
``getClosestPoints`` between the hand's links and the object's convex parts, built
exactly as the verifier builds them (hulls inset by PyBullet's margin).

The grasp record
----------------
What :func:`synthesize_hand_grasp` returns (JSON-serialisable; the hand's fields of a
grasp artefact's ``grasp.json``, beside the label and grasp point the stage adds):
``hand``, ``cage``, ``finger_length``, ``metres_per_unit``, ``base_position`` (3,) and
``base_orientation`` (4, xyzw): the palm frame in the world (metres); ``joint_names`` and
``joint_angles`` (rad; F_l for a URDF hand's prismatic joint): every moving URDF joint,
coupling followers included; ``dof``; ``preshape`` ({joint: rad}); ``opened`` ({joint:
rad} opened beyond the preshape during the approach); ``fingers``: {finger:
{``touching``, ``at_limit``, ``min_distance`` (m), with finger_collisions also
``against_finger``}}; ``all_fingers_closed``; ``min_distance`` (m, hand to object,
negative = penetration); ``palm_distance`` (m, after the approach); ``approach_reached``;
``approach_blocked`` (not reached); ``approach_attempts``; ``roll`` (rad);
``approach_travel`` (m); ``close_iterations``; ``approach_line`` ({``centre``,
``direction``}, object units); ``parameters``.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from geocage.grasp.closing import (APPROACHES, AUTOCLOSES, approach, autoclose, finger_gaps, link_distances, move_base,
                                   set_joint_angles)
from geocage.hands.library import load_hand
from geocage.hands.model import hand_urdf
from geocage.hands.spec import HandSpec
from geocage.sim import physics

PLACEMENTS = ("ball", "point")
ROLL_ANGLES_DEG = (0.0, 30.0, -30.0, 60.0, -60.0, 90.0)
GRAVITY = 9.81  # m/s^2, for the rigid motors' torque scale only
FINGER_MOTORS = ("rigid", "spec", "squeeze")
# motors="squeeze": each closing joint is driven this far past its closed angle (rad), so the
# fingers press on the object with the rigid motors' torque (an ablation: a friction grasp)
SQUEEZE_RAD = 0.2

__all__ = ["load_hand_body", "set_joint_angles", "move_base", "link_distances", "finger_gaps",
           "palm_orientation", "place_on_ball", "synthesize_hand_grasp"]


def load_hand_body(client: int, spec: HandSpec, finger_length: float, *,
                   position: np.ndarray, orientation: np.ndarray, total_mass: float | None = None,
                   fixed_base: bool = False, finger_collisions: bool = False) -> tuple[int, dict]:
    """Load the hand's URDF with its palm frame at a world pose.

    ``total_mass`` (kg) defaults to the hand's own (``spec.mass``). ``finger_collisions``
    lets the links of different fingers collide with each other (a link never collides
    with its ancestors: its own finger and the palm). Returns the body id and ``{joint
    name: PyBullet joint index}`` for every joint (the index is also that of the joint's
    child link).
    """
    flags = p.URDF_USE_INERTIA_FROM_FILE
    if finger_collisions:
        flags |= p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS
    urdf = hand_urdf(spec, finger_length, total_mass=spec.mass if total_mass is None else total_mass)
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


def hand_extent_along_z(client: int, body: int) -> float:
    """How far (m) the hand reaches beyond its palm face along the palm normal, with
    the palm at the world origin and world axes (conservative: link bounding boxes)."""
    move_base(client, body, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    return max(0.0, float(physics.aabb(client, body)[1][2]))


# ------------------------------------------------------------------- placement


def palm_orientation(normal: np.ndarray, axis: np.ndarray | None, roll: float = 0.0) -> np.ndarray:
    """Quaternion (xyzw) of the hand frame: z = -normal, x = axis x normal normalised
    (across the major axis, in the tangent plane), then turned by ``roll`` (rad) about z;
    a world axis if ``axis`` is None or parallel to the normal.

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
    frame = Rotation.from_matrix(np.column_stack([x, y, z]))
    return (frame * Rotation.from_rotvec([0.0, 0.0, roll])).as_quat()


@dataclass(frozen=True)
class Placement:
    """Where the hand goes: the approach line ``centre + t * direction`` (object units,
    direction outward, unit) and the axis that fixes the roll."""

    centre: np.ndarray
    direction: np.ndarray
    axis: np.ndarray | None


def place_on_ball(cage: str, point: np.ndarray, normal: np.ndarray, axis: np.ndarray | None,
                  line_centre: np.ndarray | None, placement: str = "ball") -> Placement:
    """The approach line of the module doc. ``placement="point"``: through the grasp point
    along its normal (this project before). point, normal, axis, line_centre : (3,) float."""
    if placement not in PLACEMENTS:
        raise ValueError(f"placement must be one of {PLACEMENTS}, got {placement!r}")
    n = normal / np.linalg.norm(normal)
    if placement == "point" or line_centre is None:
        return Placement(np.asarray(point, dtype=np.float64), n, axis)
    direction = n
    if cage == "S1" and axis is not None:
        a = axis / np.linalg.norm(axis)
        in_plane = n - np.dot(n, a) * a
        if np.linalg.norm(in_plane) > 1e-6:
            direction = in_plane / np.linalg.norm(in_plane)
    return Placement(np.asarray(line_centre, dtype=np.float64), direction, axis)


def _check_vector(value, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be a finite (3,) vector, got shape {array.shape}")
    return array


def _check_options(cage, spec, metres_per_unit, finger_length, approach_distance, palm_clearance,
                   close_threshold, joint_step, approach_mode, autoclose_mode, max_opening_deg, axis):
    """ValueError for an option synthesize_hand_grasp cannot work with; the opening cap in rad."""
    if cage not in spec.cages:
        raise ValueError(f"hand {spec.name!r} is used for cages {list(spec.cages)}, got {cage!r}")
    if metres_per_unit <= 0 or finger_length <= 0:
        raise ValueError(f"metres_per_unit and finger_length must be > 0, got "
                         f"{metres_per_unit}, {finger_length}")
    if not (approach_distance > 0 and palm_clearance > 0 and close_threshold > 0 and joint_step > 0):
        raise ValueError("approach_distance, palm_clearance, close_threshold and joint_step must be > 0")
    if approach_mode not in APPROACHES or autoclose_mode not in AUTOCLOSES:
        raise ValueError(f"approach must be one of {APPROACHES} and autoclose one of {AUTOCLOSES}, "
                         f"got {approach_mode!r}, {autoclose_mode!r}")
    if max_opening_deg is not None and not (np.isfinite(max_opening_deg) and max_opening_deg >= 0):
        raise ValueError(f"max_opening_deg must be a number >= 0 or None, got {max_opening_deg!r}")
    if cage == "S1" and axis is None:
        raise ValueError("an S1 grasp needs the ball's major axis")
    return np.inf if max_opening_deg is None else float(np.radians(max_opening_deg))


def synthesize_hand_grasp(parts: Sequence[tuple[np.ndarray, np.ndarray]], hand_name: str,
                          point: np.ndarray, normal: np.ndarray, axis: np.ndarray | None,
                          cage: str, metres_per_unit: float, *, line_centre: np.ndarray | None = None,
                          finger_length: float = 0.155, approach_distance: float = 0.5,
                          palm_clearance: float = 0.05, approach_tolerance: float = 0.1,
                          max_approach_iterations: int = 400, close_threshold: float = 0.01,
                          joint_step: float = 0.05, max_close_iterations: int = 4000,
                          finger_collisions: bool = False, inset_margin: bool = True,
                          placement: str = "ball", approach_mode: str = "palm", autoclose_mode: str = "wrap",
                          max_opening_deg: float | None = None, spec: HandSpec | None = None) -> dict:
    """Place a hand on a ball, approach, and autoclose it (module doc).

    Parameters
    ----------
    parts : list of ((k, 3) float, (m, 3) int)
        The object's convex parts, object units (bounding radius 1).
    hand_name : str
        A hand file's name (geocage.hands.library.available_hands()).
    point, normal : (3,) float
        Grasp centre p on the surface (object units) and the outward surface normal at p.
    axis : (3,) float or None
        Major axis A_r(p) of the ball. Needed for S1; for S2 it only fixes the roll.
    cage : "S2" | "S1"
        Selects the preshape; must be one of the hand's cages.
    metres_per_unit : float
        metres = object units x metres_per_unit (s F_l / pi at scale s).
    line_centre : (3,) float, optional
        The point the approach line passes through (``placement="ball"``), object units: Z_r(p)
        for S2, the ring's centre for S1 (Z_r(p) for an open path). Without it: through p.
    finger_length : float
        F_l, metres; the hand's size.
    approach_distance, palm_clearance : float
        Object units: extra gap to the object at the start; the approach stops when the palm
        (``approach_mode="palm"``) or any link (``"any_link"``) is palm_clearance from the object.
    approach_tolerance : float
        Stop the approach within this fraction of palm_clearance above it.
    max_approach_iterations, max_close_iterations : int
        Approach steps at most per attempt (moves and finger openings); autoclose steps at most.
    close_threshold : float
        Fraction of F_l: a segment touches when this close to the object.
    joint_step : float
        Largest joint increment of approach opening and autoclose, rad.
    finger_collisions : bool
        Fingers also stop against each other, and collide in the caging test.
    inset_margin : bool
        Build the object as the verifier does (hulls inset by PyBullet's margin).
    placement, approach_mode, autoclose_mode : str
        See the module doc and geocage/grasp/closing.py.
    max_opening_deg : float or None
        The palm approach opens a blocking finger's proximal joint at most this far beyond
        the preshape, degrees; None: up to the joint limits (the paper).
    spec : HandSpec, optional
        A hand already loaded (default: ``load_hand(hand_name)``).

    Returns
    -------
    dict (JSON-serialisable)
        The grasp record; the module doc ("The grasp record") lists its keys.
    """
    spec = load_hand(hand_name) if spec is None else spec
    max_opening = _check_options(cage, spec, metres_per_unit, finger_length, approach_distance, palm_clearance,
                                 close_threshold, joint_step, approach_mode, autoclose_mode, max_opening_deg, axis)
    line = _approach_line(cage, point, normal, axis, line_centre, placement)
    # what the record keeps, and the settings _close_on_object reads (the hand's own approach wins)
    parameters = {"approach_distance": approach_distance, "palm_clearance": palm_clearance,
                  "approach_tolerance": approach_tolerance, "close_threshold": close_threshold,
                  "joint_step": joint_step, "inset_margin": inset_margin, "finger_collisions": finger_collisions,
                  "placement": placement, "approach": spec.approach or approach_mode, "autoclose": autoclose_mode,
                  "max_opening_deg": max_opening_deg}
    closed = _close_on_object(parts, spec, cage, line, metres_per_unit, finger_length, parameters,
                              max_opening, max_approach_iterations, max_close_iterations)
    return _grasp_record(spec, cage, finger_length, metres_per_unit, line, closed, parameters)


def _approach_line(cage: str, point, normal, axis, line_centre, placement: str) -> Placement:
    """:func:`place_on_ball` after checking that point, normal and (if given) axis and
    line_centre are finite (3,) vectors (object units)."""
    point, normal = _check_vector(point, "point"), _check_vector(normal, "normal")
    axis = None if axis is None else _check_vector(axis, "axis")
    if line_centre is not None:
        line_centre = _check_vector(line_centre, "line_centre")
    return place_on_ball(cage, point, normal, axis, line_centre, placement)


class _ClosedHand(NamedTuple):
    """The hand :func:`_close_on_object` closed: the kept approach (:func:`approach_rolled`)
    and autoclose's outcome."""

    preshape: dict  # {revolute joint: rad}, the cage's preshape
    moved: dict  # geocage.grasp.closing.approach's result for the kept attempt
    angles: dict  # {revolute joint: rad}, closed
    orientation: np.ndarray  # (4,) xyzw, the palm's
    roll: float  # degrees about the approach line
    attempts: int  # approach attempts made
    iterations: int  # autoclose steps
    fingers: dict  # {finger: status}, see _finger_status
    min_distance: float  # m, hand to object (negative: penetration)


def _close_on_object(parts: Sequence[tuple[np.ndarray, np.ndarray]], spec: HandSpec, cage: str, line: Placement,
                     metres_per_unit: float, finger_length: float, parameters: dict, max_opening: float,
                     max_approach_iterations: int, max_close_iterations: int) -> _ClosedHand:
    """In a private PyBullet world: the object from its convex parts (object units), the hand
    fixed in its preshape, the rolled approach along ``line``, autoclose, and what touches.

    parameters : the grasp record's ``parameters`` (the options of synthesize_hand_grasp of
    those names, ``approach`` the mode in force); max_opening : rad (inf: no cap);
    finger_length : F_l, metres."""
    clearance = parameters["palm_clearance"] * metres_per_unit
    threshold = parameters["close_threshold"] * finger_length
    preshape = dict(spec.preshapes[cage])
    joint_step, finger_collisions = parameters["joint_step"], parameters["finger_collisions"]

    with physics.simulation(gravity=0.0) as client:
        obj = physics.create_convex_body(client, parts, metres_per_unit=metres_per_unit, density=1000.0,
                                         friction=1.0, inset_margin=parameters["inset_margin"])
        hand, indices = load_hand_body(client, spec, finger_length, position=np.zeros(3),
                                       orientation=np.array([0.0, 0.0, 0.0, 1.0]), fixed_base=True)
        set_joint_angles(client, hand, indices, preshape)
        reach_z = hand_extent_along_z(client, hand)
        extent = max(float(np.linalg.norm(np.asarray(v, dtype=np.float64) - line.centre, axis=1).max())
                     for v, _ in parts) * metres_per_unit
        start = extent + reach_z + parameters["approach_distance"] * metres_per_unit
        moved, angles, orientation, roll, attempts = approach_rolled(
            client, hand, obj.body_id, spec, indices, preshape, line, metres_per_unit, start_offset=start,
            clearance=clearance, finger_clearance=2.0 * threshold, tolerance=parameters["approach_tolerance"],
            max_iterations=max_approach_iterations, joint_step=joint_step, mode=parameters["approach"],
            max_opening=max_opening)
        iterations = autoclose(client, hand, obj.body_id, spec, indices, angles, finger_length=finger_length,
                               threshold=threshold, joint_step=joint_step, max_iterations=max_close_iterations,
                               finger_collisions=finger_collisions, mode=parameters["autoclose"])
        fingers = _finger_status(client, hand, obj.body_id, spec, indices, angles, threshold, finger_length,
                                 finger_collisions)
        # as the links' distances are measured everywhere else (a large query radius: Bullet's
        # answer moves by a few 1e-5 m with the radius asked)
        min_distance = min(link_distances(client, hand, obj.body_id, 4.0 * finger_length).values(),
                           default=np.inf)
    return _ClosedHand(preshape, moved, angles, orientation, roll, attempts, iterations, fingers, min_distance)


def _grasp_record(spec: HandSpec, cage: str, finger_length: float, metres_per_unit: float, line: Placement,
                  closed: _ClosedHand, parameters: dict) -> dict:
    """The JSON record :func:`synthesize_hand_grasp` returns (the module doc lists the keys)."""
    names = spec.revolute_joints
    preshape, moved, angles, fingers = closed.preshape, closed.moved, closed.angles, closed.fingers
    return {
        "hand": spec.name, "cage": cage, "finger_length": float(finger_length),
        "metres_per_unit": float(metres_per_unit),
        "base_position": [float(v) for v in moved["position"]],
        "base_orientation": [float(v) for v in closed.orientation],
        "joint_names": names, "joint_angles": [float(angles[name]) for name in names], "dof": spec.dof,
        "preshape": {name: float(preshape[name]) for name in names},
        "opened": {name: float(value) for name, value in sorted(moved["opened"].items())},
        "fingers": fingers,
        "all_fingers_closed": bool(all(f["touching"] or f["at_limit"] or f.get("against_finger")
                                       for f in fingers.values())),
        "min_distance": float(closed.min_distance), "palm_distance": float(moved["distance"]),
        "approach_reached": moved["reached"], "approach_blocked": not moved["reached"],
        "approach_attempts": closed.attempts, "roll": float(np.radians(closed.roll)),
        "approach_travel": moved["travel"], "close_iterations": int(closed.iterations),
        "approach_line": {"centre": [float(v) for v in line.centre], "direction": [float(v) for v in line.direction]},
        "parameters": parameters,
    }


def approach_rolled(client: int, hand: int, obj: int, spec: HandSpec, indices: dict, preshape: dict,
                    line: Placement, metres_per_unit: float, *, start_offset: float, mode: str,
                    **options) -> tuple[dict, dict, np.ndarray, float, int]:
    """The approach of the module doc along ``line`` (object units), from the preshape, rolled
    about the line by ROLL_ANGLES_DEG in turn until the palm reaches its clearance (``mode``
    "any_link": the first roll only). ``options``: geocage.grasp.closing.approach's clearance,
    finger_clearance, tolerance, max_iterations, joint_step and max_opening (metres, rad).

    Leaves the hand at the kept attempt (the first that reached, else the one that got the
    palm closest) and returns its approach result, joint angles (with any opening), palm
    orientation (4,) xyzw, roll (degrees) and the number of attempts made.
    """
    centre = line.centre * metres_per_unit
    best, attempts = None, 0
    for roll in ROLL_ANGLES_DEG:
        attempts += 1
        angles = dict(preshape)
        set_joint_angles(client, hand, indices, angles)
        orientation = palm_orientation(line.direction, line.axis, np.radians(roll))
        moved = approach(client, hand, obj, spec, indices, angles, centre=centre, direction=line.direction,
                         orientation=orientation, start_offset=start_offset, mode=mode, **options)
        if best is None or moved["distance"] < best[0]["distance"]:
            best = (moved, dict(angles), orientation, roll)
        if moved["reached"] or mode == "any_link":
            break
    moved, angles, orientation, roll = best
    set_joint_angles(client, hand, indices, angles)
    move_base(client, hand, moved["position"], orientation)
    return moved, angles, orientation, roll, attempts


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
                       for joint in spec.driving_joints(finger))
        status[finger] = {"touching": bool(nearest <= threshold * (1 + 1e-6)),
                          "at_limit": bool(at_limit),
                          "min_distance": float(nearest) if np.isfinite(nearest) else None}
        if finger_collisions:
            status[finger]["against_finger"] = bool(gap <= threshold * (1 + 1e-6))
    return status
