"""A geometric caging certificate: can the object leave the fixed, closed hand?

The shake test (geocage.sim.shake) asks whether the object stays in the hand under random
motions, with friction. Caging is geometric: the object is caged when no collision-free path
takes it from its pose to far away while the hand stays fixed. ``certify_grasp`` searches
for such a path.

World
    PyBullet, DIRECT, no dynamics: the hand built by the same builder the shake test uses
    (an articulated hand at its closed joint angles, a net as its spheres), never stepped,
    and the object (the convex parts, hulls inset by Bullet's margin as in the shake test).
    Only ``resetBasePositionAndOrientation`` of the object and collision queries are used.

State space
    SE(3), the object's centre of mass c and its orientation q. OMPL plans in
    ``x = (c - h) / rho`` (h: the hand's reference point, rho: the object's radius about its
    centre of mass), so that a unit of translation moves the object as far as a rotation of
    about a radian. Bounds: a cube of half side ``bounds_factor * R / rho`` about h.

Validity
    A state is valid when no part of the object penetrates a link (sphere) of the hand by
    more than ``penetration`` metres (PyBullet's ``getClosestPoints``; default 1 mm: the
    shake test's own trajectories, mapped into the fixed hand, sink up to 0.7 mm into the
    fingers where the object slides out, measured on three dropped grasps). Fingers among
    themselves do not matter: the hand is fixed.

Force rollouts
    Before planning, the object is pushed out of the held hand by a constant force along
    14 directions in turn (-z first: gravity with the hand still), without friction
    (class _Rollouts). Sampling planners miss the escapes that slide along the fingers
    (narrow passages); a push finds them in a few hundred steps. A rollout only proposes
    a path: it counts when validate_path accepts it.

Goal
    The object's centre farther than ``R = reach + rho`` from h, where ``reach`` bounds the
    distance of any point of the hand from h (geocage.sim.hand.hand_reach): then no point of the
    object can touch the hand, and it is out. The planner is given ``goal_states`` poses of
    that region (on the sphere of radius ``goal_factor * R`` about h, seeded directions and
    orientations), which a bidirectional planner grows a tree from.

Proof
    OMPL checks its motions at a state-space resolution of ``delta / (2 rho)`` (OMPL's SO(3)
    distance is half the rotation angle, so no point of the object moves more than ``delta``
    between checked states). ``delta`` is ``resolution`` x the thinnest hand link (a box's
    smallest side, a sphere's diameter). A path found is checked again here, on its own, by
    :func:`validate_path`: each segment (linear in c, slerp in q) is walked in steps that
    move no point of the object by more than max(clearance, delta), where clearance is the
    object's distance to the hand at the step's start (conservative advancement: a move
    shorter than the clearance cannot collide). Only a path that passes is an ``escaped``
    verdict, and its poses are returned: that is a proof (up to Bullet's distance
    accuracy). ``no_escape_found`` within the budget is evidence of a cage, not a proof.

Escape energy
    With gravity along -z, lifting the object's centre by l costs ``l * g`` per kg. A valid
    escape path whose centre rises at most l above the start bounds the escape energy by l.
    After the first escape, ``energy_checks`` state checks are spent searching under a
    ceiling (states with c_z - c_z(start) > ceiling are invalid): bisection between 0 and
    the best bound so far, each try with an equal share of the time; each path found lowers
    the bound to its own highest point. (Not an optimising planner with that cost: OMPL's
    optimising planners minimise path-additive costs, which a maximum is not, and a
    ceiling turns the minimax into feasibility questions RRT-Connect answers fast.) The
    bound is reported in metres and as a fraction of the object's bounding diameter.

Determinism
    OMPL's global RNG is seeded from the task's seed before the planner is made, the goal
    poses come from a numpy generator of the same seed, the rollouts are a fixed number of
    steps, and every planner run ends after a number of state checks (``max_checks``,
    ``energy_checks``), not after a time: the certificate is the same on every run and
    machine. ``time_limit`` only caps a search that would take too long; a search it
    stops says so (``timed_out``) and is the one exception.
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple, Sequence

import numpy as np
import pybullet as p

from geocage.sim import physics
from geocage.sim.hand import as_hand_builder, hand_reach

PLANNERS = ("RRTConnect", "RRT", "KPIECE1", "BKPIECE1", "LBKPIECE1", "BITstar", "AORRTC", "PRM")
OUTCOMES = ("escaped", "no_escape_found")


class Problem(NamedTuple):
    """The bodies and sizes of one escape search (metres)."""

    client: int
    obj: int
    hand: int
    start_position: np.ndarray  # (3,) the object's centre of mass at the grasp
    start_orientation: np.ndarray  # (4,) xyzw
    reference: np.ndarray  # (3,) the hand's reference point h
    radius: float  # rho: bound on |object point - its centre of mass|
    reach: float  # bound on |hand point - h|
    delta: float  # largest move of an object point between checked states
    penetration: float  # allowed penetration depth


# ------------------------------------------------------------------------- geometry


def thinnest_link(client: int, hand: int) -> float:
    """The smallest thickness (m) of any collision shape of the hand: a box's smallest side,
    a sphere's diameter, a cylinder's or capsule's diameter."""
    thinnest = math.inf
    for link in range(-1, p.getNumJoints(hand, physicsClientId=client)):
        for row in p.getCollisionShapeData(hand, link, physicsClientId=client):
            kind, size = row[2], row[3]
            if kind == p.GEOM_BOX:
                thinnest = min(thinnest, min(size))
            elif kind == p.GEOM_SPHERE:
                thinnest = min(thinnest, 2.0 * size[0])
            elif kind in (p.GEOM_CYLINDER, p.GEOM_CAPSULE):
                thinnest = min(thinnest, 2.0 * size[1])
    return float(thinnest)


def clearance(problem: Problem, position: np.ndarray, orientation: np.ndarray, radius: float = 0.0) -> float:
    """Signed distance (m) of the object, put at the pose, to the hand; ``radius`` if they
    are farther apart than that (the query radius)."""
    p.resetBasePositionAndOrientation(problem.obj, position, orientation, physicsClientId=problem.client)
    points = p.getClosestPoints(problem.obj, problem.hand, radius, physicsClientId=problem.client)
    return min((point[8] for point in points), default=radius)


def is_valid(problem: Problem, position: np.ndarray, orientation: np.ndarray) -> bool:
    """The object at the pose penetrates no link of the hand by more than the tolerance."""
    if np.linalg.norm(position - problem.reference) > problem.reach + problem.radius:
        return True  # out of reach of every hand point
    return clearance(problem, position, orientation) >= -problem.penetration


def _slerp(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    dot = float(np.dot(a, b))
    if dot < 0.0:
        b, dot = -b, -dot
    if dot > 1.0 - 1e-12:
        q = a + t * (b - a)
    else:
        theta = math.acos(dot)
        q = (math.sin((1 - t) * theta) * a + math.sin(t * theta) * b) / math.sin(theta)
    return q / np.linalg.norm(q)


def rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad) of the rotation between two unit quaternions."""
    return 2.0 * math.acos(min(1.0, abs(float(np.dot(a, b)))))


def validate_path(problem: Problem, positions: np.ndarray, orientations: np.ndarray,
                  ceiling: float = math.inf) -> tuple[bool, np.ndarray, int]:
    """Walk the path (centre positions (N, 3), orientations (N, 4) xyzw) segment by segment
    in steps that move no object point by more than max(clearance, delta) (module doc).

    Returns (valid, the highest rise of the centre above the start (m) over the walked
    states before the centre first leaves the sphere of radius reach + rho about h (out of
    the hand's reach every further motion is free), states checked)."""
    top, checks, out = 0.0, 0, False
    z0 = float(problem.start_position[2])
    outer = problem.reach + problem.radius
    for i in range(len(positions) - 1):
        a, b = positions[i], positions[i + 1]
        qa, qb = orientations[i], orientations[i + 1]
        # bound on the move of any object point over the whole segment
        length = float(np.linalg.norm(b - a)) + problem.radius * rotation_angle(qa, qb)
        t = 0.0
        while True:
            c = a + t * (b - a)
            q = _slerp(qa, qb, t)
            checks += 1
            distance = float(np.linalg.norm(c - problem.reference))
            out = out or distance > outer  # free: the rise after this costs no escape energy
            if not out:
                top = max(top, float(c[2]) - z0)
                if top > ceiling + 1e-12:
                    return False, top, checks
            if distance > outer:
                gap = distance - outer
            else:
                gap = clearance(problem, c, q, radius=4.0 * problem.delta)
                if gap < -problem.penetration:
                    return False, top, checks
            if t >= 1.0 or length <= 0.0:
                break
            t = min(1.0, t + max(gap, problem.delta) / length)
    return True, top, checks


def drop_lift(problem: Problem, positions: np.ndarray, orientations: np.ndarray, top: float,
              per_segment: int = 8) -> tuple[float, int]:
    """The escape-energy bound of a valid path: the rise of the centre above the start
    until the first state from which the object can fall straight down (-z) out of the
    hand's reach without touching it (falling costs no energy), or ``top`` (the rise until
    it is out of reach) if that comes first. The centre moves linearly along a segment, so
    its highest point up to a state is at a waypoint or the state itself. Returns (bound,
    states checked)."""
    outer = problem.reach + problem.radius
    z0, highest, checks = float(problem.start_position[2]), -math.inf, 0
    for i in range(len(positions) - 1):
        for t in np.arange(per_segment) / per_segment:
            c = positions[i] + t * (positions[i + 1] - positions[i])
            q = _slerp(orientations[i], orientations[i + 1], t)
            highest = max(highest, float(c[2]) - z0)
            if highest >= top:
                return top, checks
            below = c - np.array([0.0, 0.0, float(c[2] - problem.reference[2]) + outer + problem.delta])
            ok, _, count = validate_path(problem, np.array([c, below]), np.array([q, q]))
            checks += count
            if ok:
                return max(highest, 0.0), checks
    return top, checks


# ------------------------------------------------------------------------- force rollouts


def rollout_directions() -> np.ndarray:
    """Directions of the constant forces a rollout pushes the object with, (14, 3): gravity's
    -z first, then the other five axis directions and the eight diagonals."""
    axes = [(0, 0, -1), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1)]
    diagonals = [(x, y, z) for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)]
    directions = np.array(axes + diagonals, dtype=np.float64)
    return directions / np.linalg.norm(directions, axis=1, keepdims=True)


class _Rollouts:
    """The object pushed out of the held hand by a constant force, without friction.

    A cheap way to find the escapes a sampling planner misses in narrow passages: where the
    object slides along the fingers. The hand is held as in the shake test (its reference
    frame fixed by a constraint, its joints by their motors); each rollout starts from the
    grasp, accelerates the object at ``acceleration`` along one direction, and ends when
    the object is out of the hand's reach, stuck (no point of it moved more than ``still``
    metres over the last ``settle`` steps), or after three times the time a free fall would take to carry it out of
    reach (at most ``steps`` steps). The object's poses relative to the hand's
    reference frame, mapped onto the hand's initial pose, form a path that is then checked
    like any other (validate_path): the physics only proposes, the geometry decides.
    """

    def __init__(self, problem: Problem, reference_orientation: np.ndarray, *, steps: int, acceleration: float,
                 record_every: int = 4, settle: int = 12, still: float = 5e-4):
        client, hand = problem.client, problem.hand
        self.problem, self.steps, self.acceleration = problem, steps, acceleration
        self.record_every, self.settle, self.still = record_every, settle, still
        self.hand_base = physics.body_pose(client, hand)
        self.joints = [j for j in range(p.getNumJoints(hand, physicsClientId=client))
                       if p.getJointInfo(hand, j, physicsClientId=client)[2] != p.JOINT_FIXED]
        self.angles = [row[0] for row in p.getJointStates(hand, self.joints, physicsClientId=client)] \
            if self.joints else []
        self.local = physics.frame_pose_in_body(client, hand, problem.reference, reference_orientation)
        self.reference_orientation = np.asarray(reference_orientation, dtype=np.float64)
        masses = physics.total_mass(client, hand, problem.obj)
        for body in (hand, problem.obj):
            physics.set_contact_properties(client, body, 0.0)
        self.hold = physics.hold_body(client, hand, problem.reference, reference_orientation,
                                      1000.0 * masses * max(acceleration, 1.0))

    def reset(self) -> None:
        client, problem = self.problem.client, self.problem
        p.resetBasePositionAndOrientation(problem.hand, *self.hand_base, physicsClientId=client)
        p.resetBaseVelocity(problem.hand, [0, 0, 0], [0, 0, 0], physicsClientId=client)
        for joint, angle in zip(self.joints, self.angles):
            p.resetJointState(problem.hand, joint, angle, 0.0, physicsClientId=client)
        p.resetBasePositionAndOrientation(problem.obj, problem.start_position, problem.start_orientation,
                                          physicsClientId=client)
        p.resetBaseVelocity(problem.obj, [0, 0, 0], [0, 0, 0], physicsClientId=client)
        p.setGravity(0, 0, 0, physicsClientId=client)

    def _relative_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's centre of mass pose relative to the hand's reference frame now, put
        where that frame was at the start."""
        client, problem = self.problem.client, self.problem
        ref_position, ref_orientation = physics.frame_pose_in_world(client, problem.hand, *self.local)
        position, orientation = physics.body_pose(client, problem.obj)
        inverse = p.invertTransform(ref_position.tolist(), ref_orientation.tolist())
        local = p.multiplyTransforms(inverse[0], inverse[1], position.tolist(), orientation.tolist())
        world = p.multiplyTransforms(problem.reference.tolist(), self.reference_orientation.tolist(), local[0], local[1])
        return np.asarray(world[0]), np.asarray(world[1])

    def run(self, direction: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray] | None, int]:
        """One rollout: (the path (positions (N, 3), quaternions (N, 4)) if the object got
        out of reach, else None; steps simulated). Leaves the world as it found it."""
        client, problem = self.problem.client, self.problem
        outer = problem.reach + problem.radius
        self.reset()
        p.setGravity(*(self.acceleration * np.asarray(direction, dtype=np.float64)), physicsClientId=client)
        positions, orientations = [problem.start_position.copy()], [problem.start_orientation.copy()]
        # three times the time a free fall at this acceleration takes to carry the centre out of reach
        time_step = p.getPhysicsEngineParameters(physicsClientId=client)["fixedTimeStep"]
        needed = int(math.ceil(3.0 * math.sqrt(2.0 * outer / max(self.acceleration, 1e-9)) / time_step))
        found, step = False, 0
        for step in range(1, min(self.steps, max(needed, self.settle)) + 1):
            p.stepSimulation(physicsClientId=client)
            if step % self.record_every:
                continue
            position, orientation = self._relative_pose()
            positions.append(position)
            orientations.append(orientation)
            if np.linalg.norm(position - problem.reference) > outer:
                found = True
                break
            window = self.settle // self.record_every  # samples: stuck when it has barely moved over them
            if step >= self.settle and len(positions) > window:
                moved = np.linalg.norm(positions[-1] - positions[-1 - window])
                turned = rotation_angle(orientations[-1], orientations[-1 - window])
                if moved + problem.radius * turned < self.still:
                    break
        self.reset()
        return ((np.array(positions), np.array(orientations)) if found else None), step


# ------------------------------------------------------------------------- planning


def _ompl():
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    return ob, og, ou


def _goal_poses(rng: np.random.Generator, count: int, radius: float) -> tuple[np.ndarray, np.ndarray]:
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    quaternions = rng.normal(size=(count, 4))
    quaternions /= np.linalg.norm(quaternions, axis=1, keepdims=True)
    return directions * radius, quaternions


class _Search:
    """One OMPL space over the problem; ``plan`` runs a planner under an optional ceiling."""

    def __init__(self, problem: Problem, seed: int, *, bounds_factor: float, goal_factor: float,
                 goal_states: int):
        ob, og, ou = self.ob, self.og, self.ou = _ompl()
        self.problem = problem
        self.checks = 0
        self.timed_out = False
        self.ceiling = math.inf
        rho = problem.radius
        self.outer = (problem.reach + problem.radius) / rho  # goal radius R, in units of rho
        self.space = ob.SE3StateSpace()
        bounds = ob.RealVectorBounds(3)
        bounds.setLow(-bounds_factor * self.outer)
        bounds.setHigh(bounds_factor * self.outer)
        self.space.setBounds(bounds)
        self.goal = _goal_poses(np.random.default_rng(seed), goal_states, goal_factor * self.outer)

    def _pose(self, state) -> tuple[np.ndarray, np.ndarray]:
        rotation = state.rotation()
        position = self.problem.reference + self.problem.radius * np.array([state.getX(), state.getY(), state.getZ()])
        return position, np.array([rotation.x, rotation.y, rotation.z, rotation.w])

    def _valid(self, state) -> bool:
        self.checks += 1
        position, orientation = self._pose(state)
        inside = np.linalg.norm(position - self.problem.reference) <= self.problem.reach + self.problem.radius
        if inside and position[2] - self.problem.start_position[2] > self.ceiling:
            return False
        return is_valid(self.problem, position, orientation)

    def _state(self, position: np.ndarray, orientation: np.ndarray):
        state = self.space.allocState()
        x = (np.asarray(position) - self.problem.reference) / self.problem.radius
        state.setXYZ(*map(float, x))
        rotation = state.rotation()
        rotation.x, rotation.y, rotation.z, rotation.w = map(float, orientation)
        return state

    def plan(self, planner: str, max_checks: float, deadline: float,
             ceiling: float = math.inf) -> tuple[np.ndarray, np.ndarray] | None:
        """A path of centre positions (N, 3) and orientations (N, 4), or None. The planner
        stops after ``max_checks`` state checks (deterministic) or at ``deadline``
        (time.perf_counter(), a safety cap; ``self.timed_out`` says it struck)."""
        ob, og = self.ob, self.og
        self.ceiling = ceiling
        si = ob.SpaceInformation(self.space)
        si.setStateValidityChecker(self._valid)
        # no object point moves more than delta between the states OMPL checks (module doc)
        step = self.problem.delta / (2.0 * self.problem.radius)
        si.setStateValidityCheckingResolution(min(0.5, step / self.space.getMaximumExtent()))
        si.setup()
        pdef = ob.ProblemDefinition(si)
        pdef.addStartState(self._state(self.problem.start_position, self.problem.start_orientation))
        goal = ob.GoalStates(si)
        for position, orientation in zip(*self.goal):
            goal.addState(self._state(self.problem.reference + self.problem.radius * position, orientation))
        pdef.setGoal(goal)
        solver = getattr(og, planner)(si)
        solver.setProblemDefinition(pdef)
        solver.setup()
        first = self.checks

        def stop() -> bool:
            if time.perf_counter() > deadline:
                self.timed_out = True
                return True
            return self.checks - first >= max_checks

        status = solver.solve(ob.PlannerTerminationCondition(stop))
        if not pdef.hasExactSolution() or str(status) != "Exact solution":
            return None
        path = pdef.getSolutionPath()
        poses = [self._pose(path.getState(i)) for i in range(path.getStateCount())]
        return np.array([c for c, _ in poses]), np.array([q for _, q in poses])


class _World(NamedTuple):
    """The escape search's world, as :func:`_escape_world` built it."""

    problem: Problem
    body: physics.ConvexBody  # the object
    hand: physics.HandBody  # the closed hand, as its builder placed it
    start_clearance: float  # m, the object's signed distance to the hand at the grasp


class _Escapes:
    """What the search found so far: the best valid escape path, its lift bound, the first
    path's bound, and the counts and times :func:`_certificate` reports."""

    def __init__(self, problem: Problem):
        self.problem = problem
        self.best: tuple[tuple[np.ndarray, np.ndarray], float] | None = None  # ((positions, quaternions), lift)
        self.first: float | None = None  # lift bound (m) of the first path accepted
        self.found_by: str | None = None
        self.validation_checks = 0
        self.rollout_steps = 0
        self.checks = 0  # states checked by the planner during the search for a first escape
        self.search_time = self.energy_time = 0.0  # s, wall clock

    def lift_of(self, path: tuple[np.ndarray, np.ndarray], ceiling: float = math.inf) -> float | None:
        """The escape-energy bound (m) of a path (positions (N, 3) m, quaternions (N, 4) xyzw)
        if :func:`validate_path` accepts it under ``ceiling`` (m), else None; counts the
        states both checks spend."""
        ok, top, count = validate_path(self.problem, *path, ceiling=ceiling)
        self.validation_checks += count
        if not ok:
            return None
        top, count = drop_lift(self.problem, *path, top)
        self.validation_checks += count
        return top

    def accept(self, path: tuple[np.ndarray, np.ndarray]) -> bool:
        """Keep the path as the first escape if it is valid (no ceiling)."""
        top = self.lift_of(path)
        if top is None:
            return False
        self.best, self.first = (path, top), top
        return True


def _checked_budget(planner: str, time_limit: float, max_checks: int | None, energy_checks: int,
                    energy_tries: int, resolution: float) -> float:
    """The planner's state-check budget (inf: only the time limit) after checking the options."""
    if planner not in PLANNERS:
        raise ValueError(f"certify.planner must be one of {PLANNERS}, got {planner!r}")
    if not (time_limit > 0 and (max_checks is None or max_checks > 0) and energy_checks >= 0
            and energy_tries >= 0 and 0 < resolution <= 1):
        raise ValueError("certify: time_limit and max_checks must be > 0, energy_checks and energy_tries >= 0, "
                         "0 < resolution <= 1")
    return math.inf if max_checks is None else int(max_checks)


def _escape_world(client: int, parts: Sequence[tuple[np.ndarray, np.ndarray]], builder, metres_per_unit: float, *,
                  penetration: float, resolution: float, density: float, inset_margin: bool) -> _World:
    """Build the object and the closed hand in ``client`` and measure the problem's sizes
    (metres): rho, the hand's reach, delta, and the clearance at the grasp."""
    obj = physics.create_convex_body(client, parts, metres_per_unit=metres_per_unit, density=density,
                                     friction=1.0, inset_margin=inset_margin)
    built = builder(client, physics.HandContext(metres_per_unit, obj.mass, 1.0))
    start_position, start_orientation = (np.array(v, dtype=np.float64) for v in
                                         p.getBasePositionAndOrientation(obj.body_id, physicsClientId=client))
    points = np.concatenate([np.asarray(v, dtype=np.float64) for v, _ in parts]) * metres_per_unit
    radius = float(np.linalg.norm(points - obj.center_of_mass, axis=1).max())  # rho
    reference = np.asarray(built.reference_position, dtype=np.float64)
    reach = hand_reach(client, built.body_id, reference)
    if not math.isfinite(reach):
        raise ValueError("the hand has a joint that is neither revolute, prismatic nor fixed: no bound on its reach")
    delta = resolution * min(thinnest_link(client, built.body_id), radius)
    problem = Problem(client, obj.body_id, built.body_id, start_position, start_orientation, reference,
                      radius, reach, delta, float(penetration))
    start_clearance = clearance(problem, start_position, start_orientation, radius=radius)
    return _World(problem, obj, built, start_clearance)


def _rollout_escape(world: _World, escapes: _Escapes, steps: int, acceleration: float) -> None:
    """Push the object out along each of rollout_directions() in turn (at most ``steps``
    steps at ``acceleration`` m/s^2) until a rollout's path is accepted; removes the hold."""
    problem = world.problem
    rollouts = _Rollouts(problem, np.asarray(world.hand.reference_orientation, dtype=np.float64),
                         steps=steps, acceleration=acceleration)
    for index, direction in enumerate(rollout_directions()):
        path, run_steps = rollouts.run(direction)
        escapes.rollout_steps += run_steps
        if path is not None and escapes.accept(path):
            escapes.found_by = f"rollout {index}"
            break
    p.removeConstraint(rollouts.hold, physicsClientId=problem.client)


def _lower_lift(search: _Search, escapes: _Escapes, planner: str, checks_per_try: int, tries: int,
                deadline: float) -> None:
    """Bisect the escape-energy bound between 0 and the best path's lift (m): each try plans
    under a ceiling half way, ``checks_per_try`` state checks each; a valid path found
    lowers the bound to its own lift, a failure raises the low end to the ceiling."""
    low_bound = 0.0
    for _ in range(tries):
        ceiling = 0.5 * (low_bound + escapes.best[1])
        path = search.plan(planner, checks_per_try, deadline, ceiling)
        top = None if path is None else escapes.lift_of(path, ceiling=ceiling)
        if top is not None and top < escapes.best[1]:
            escapes.best = (path, top)
        else:
            low_bound = ceiling


def _search_escapes(world: _World, search: _Search, seed: int, *, planner: str, budget: float,
                    time_limit: float, penetration: float, rollout_steps: int, rollout_acceleration: float,
                    energy_checks: int, energy_tries: int) -> _Escapes:
    """Seed OMPL; look for a first escape (force rollouts, then the planner with ``budget``
    state checks) unless the grasp already penetrates the hand; then lower its lift bound
    (:func:`_lower_lift`). ``time_limit`` (s) caps both searches."""
    from ompl import util as ou

    ou.RNG.setSeed(int(seed) % (2 ** 31 - 1) + 1)
    escapes = _Escapes(world.problem)
    began = time.perf_counter()
    deadline = began + time_limit
    if world.start_clearance >= -penetration:
        if rollout_steps > 0:
            _rollout_escape(world, escapes, rollout_steps, rollout_acceleration)
        if escapes.best is None:
            path = search.plan(planner, budget, deadline)
            if path is not None and escapes.accept(path):
                escapes.found_by = "planner"
    escapes.search_time = time.perf_counter() - began
    escapes.checks = search.checks
    began = time.perf_counter()
    if escapes.best is not None and energy_tries > 0 and energy_checks > 0 and escapes.best[1] > 0:
        _lower_lift(search, escapes, planner, energy_checks // energy_tries, energy_tries, deadline)
    escapes.energy_time = time.perf_counter() - began
    return escapes


def _certificate(world: _World, escapes: _Escapes, timed_out: bool, metres_per_unit: float) -> dict:
    """certify_grasp's result dict (JSON-serialisable; keys in its docstring)."""
    problem, obj = world.problem, world.body
    local = {"center_of_mass": obj.center_of_mass.tolist(), "principal_axes": obj.principal_axes.tolist()}
    result = {"outcome": OUTCOMES[0] if escapes.best else OUTCOMES[1], "found_by": escapes.found_by,
              "timed_out": bool(timed_out),
              "rollout_steps": int(escapes.rollout_steps), "checks": int(escapes.checks),
              "validation_checks": int(escapes.validation_checks), "delta": float(problem.delta),
              "reach": float(problem.reach), "object_radius": problem.radius,
              "start_clearance": float(world.start_clearance),
              "search_time": escapes.search_time, "energy_time": escapes.energy_time,
              "object_inertial_frame": local,
              "start": {"position": problem.start_position.tolist(),
                        "quaternion": problem.start_orientation.tolist()},
              "path": None, "path_length": None, "lift": None, "lift_fraction": None, "energy_per_kg": None,
              "first_lift": None}
    if escapes.best is not None:
        (positions, quaternions), top = escapes.best
        top = 0.0 if top < 1e-12 else top  # rounding of c_z - c_z(start) along a level path
        result.update(path={"positions": positions.tolist(), "quaternions": quaternions.tolist()},
                      path_length=float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum()),
                      lift=float(top), lift_fraction=float(top / (2.0 * metres_per_unit)),
                      energy_per_kg=float(top * 9.81), first_lift=float(escapes.first))
    return result


def certify_grasp(parts: Sequence[tuple[np.ndarray, np.ndarray]], hand, metres_per_unit: float, seed: int, *,
                  max_checks: int | None = 10000, time_limit: float = 10.0, planner: str = "RRTConnect",
                  penetration: float = 0.001, resolution: float = 0.5, energy_checks: int = 4000,
                  energy_tries: int = 4, bounds_factor: float = 1.25, goal_factor: float = 1.05, goal_states: int = 16,
                  rollout_steps: int = 240, rollout_acceleration: float = 9.81,
                  inset_margin: bool = True, density: float = 1000.0) -> dict:
    """Search for a path that takes the object out of the fixed, closed hand (module doc).

    Parameters
    ----------
    parts : list of ((k, 3) float, (m, 3) int)
        The object's convex parts, object units (bounding radius 1).
    hand : ((n, 3) float, (n,) float) or HandBuilder
        A net of spheres (centres, radii, object units) or a builder, as for
        geocage.sim.shake.verify_grasp; the builder's motors do not matter (nothing is stepped).
    metres_per_unit : float
        Object units to metres.
    seed : int
        Seeds OMPL's RNG and the goal poses.
    max_checks : int or None
        The planner's budget: state checks (deterministic: the same search on every
        machine). None: only the time limit.
    time_limit : float
        Seconds, a cap on the whole search (rollouts, planner, energy). A search it stops
        (``timed_out``) depends on the machine's speed.
    planner : str
        One of PLANNERS (OMPL geometric planners).
    penetration, resolution : float
        Allowed penetration depth, m; delta as a fraction of the thinnest hand link.
    energy_checks, energy_tries : int
        State checks, shared equally by the bisection tries, for lowering the escape-energy
        bound after an escape.
    bounds_factor, goal_factor, goal_states : float, float, int
        State bounds and goal sphere as multiples of R = reach + rho; goal poses given to the planner.
    rollout_steps, rollout_acceleration : int, float
        Before planning, force rollouts (class _Rollouts) along each of rollout_directions(),
        at most this many steps of 1/240 s each at this acceleration (m/s^2); 0 steps: none.
    inset_margin, density : as for the shake test (the object is built the same way).

    Returns
    -------
    dict (JSON-serialisable)
        ``outcome`` ("escaped" or "no_escape_found"), ``found_by`` ("rollout k": the k-th
        force rollout, "planner", or None), ``timed_out`` (the time limit, not the check
        budget, ended a planner run), ``rollout_steps`` (simulated), ``path`` (escaped: ``positions``
        (N, 3) m and ``quaternions`` (N, 4) xyzw of the object's centre of mass, world
        frame, the grasp's pose first), ``path_length`` (m, of the centre), ``lift`` (m, the
        escape-energy bound: the lowest highest rise of the centre over the paths found;
        None without escape), ``lift_fraction`` (lift / the object's bounding diameter),
        ``energy_per_kg`` (J/kg = lift x 9.81), ``first_lift`` (of the first path),
        ``checks`` (states checked by the planner), ``validation_checks``, ``delta`` (m),
        ``reach`` (m), ``object_radius`` (m), ``start_clearance`` (m),
        ``start`` (``position``, ``quaternion``: the centre of mass at the grasp),
        ``object_inertial_frame`` (``center_of_mass`` (3,) and ``principal_axes`` (3, 3) in
        the object frame, metres: for :func:`object_frames`), ``search_time`` and
        ``energy_time`` (s, wall clock: for meta.json, not for artefacts).
    """
    budget = _checked_budget(planner, time_limit, max_checks, energy_checks, energy_tries, resolution)
    builder = as_hand_builder(hand, 10.0)
    # Bullet keeps contact points within 0.02 object units, as in the shake test (its fixed
    # 0.02 m would be 0.4 units at scale 1: thousands of idle pairs in a closed net)
    with physics.simulation(gravity=0.0, contact_breaking_threshold=0.02 * metres_per_unit) as client:
        world = _escape_world(client, parts, builder, metres_per_unit, penetration=penetration,
                              resolution=resolution, density=density, inset_margin=inset_margin)
        search = _Search(world.problem, seed, bounds_factor=bounds_factor, goal_factor=goal_factor,
                         goal_states=goal_states)
        escapes = _search_escapes(world, search, seed, planner=planner, budget=budget, time_limit=time_limit,
                                  penetration=penetration, rollout_steps=rollout_steps, energy_tries=energy_tries,
                                  rollout_acceleration=rollout_acceleration, energy_checks=energy_checks)
    return _certificate(world, escapes, search.timed_out, metres_per_unit)


# ------------------------------------------------------------------------- drawing


def interpolate_path(positions: np.ndarray, quaternions: np.ndarray, per_segment: int) -> tuple[np.ndarray, np.ndarray]:
    """The path with ``per_segment`` states per segment (linear in c, slerp in q): (M, 3), (M, 4)."""
    out_c, out_q = [], []
    for i in range(len(positions) - 1):
        for t in np.arange(per_segment) / per_segment:
            out_c.append(positions[i] + t * (positions[i + 1] - positions[i]))
            out_q.append(_slerp(quaternions[i], quaternions[i + 1], t))
    out_c.append(positions[-1])
    out_q.append(quaternions[-1] / np.linalg.norm(quaternions[-1]))
    return np.array(out_c), np.array(out_q)


def object_frames(positions: np.ndarray, quaternions: np.ndarray, center_of_mass: np.ndarray,
                  principal_axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poses of the body's inertial frame (M, 3) / (M, 4) -> poses of the object frame (the
    frame the parts' vertices are given in, metres), as geocage.sim.physics.object_frame_pose."""
    from scipy.spatial.transform import Rotation

    world_object = Rotation.from_quat(quaternions) * Rotation.from_matrix(np.asarray(principal_axes)).inv()
    return positions - world_object.apply(np.asarray(center_of_mass)), world_object.as_quat()


def hand_drawing(hand, metres_per_unit: float, object_mass: float = 1.0) -> dict | None:
    """What geocage.reporting.viewer.log_hand_static needs to draw an articulated hand as the builder
    places it (``shapes``, ``link_names``, ``positions`` (L, 3), ``quaternions`` (L, 4)); None
    for a net of spheres."""
    if not callable(hand):
        return None
    from geocage.sim.hand import HandSampler

    with physics.simulation(gravity=0.0) as client:
        built = hand(client, physics.HandContext(metres_per_unit, object_mass, 1.0))
        sampler = HandSampler(client, built.body_id, 1)
        sampler.sample(0)
        timeline = sampler.timeline()
    return {"shapes": timeline["shapes"], "link_names": timeline["link_names"],
            "positions": timeline["link_position"][0], "quaternions": timeline["link_quaternion"][0]}
