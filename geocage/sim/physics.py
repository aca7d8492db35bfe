"""Small PyBullet helpers for every simulation of the project: the caging test (paper
Section V-A), placing and closing a hand, the caging certificate.

Every function takes the PyBullet client id explicitly: stages run in parallel
processes and each task owns a private ``p.DIRECT`` connection, so there is no
global connection anywhere in the project.

Frames and units
----------------
The simulation works in metres, z up, gravity along -z. The world frame is the
object frame scaled to metres (``metres = object_units * metres_per_unit``), so at
the start the object sits where the geometry stages put it. Quaternions are
``(x, y, z, w)`` as in PyBullet and ``scipy.spatial.transform.Rotation``.

Bodies
------
* The object is one dynamic rigid body, a compound of its convex parts. Its body
  frame is the centre of mass with axes along the principal axes of inertia, so the
  inertia PyBullet uses is the true one of the union of the parts (Bullet would
  otherwise approximate it from the bounding box). :class:`ConvexBody` keeps the
  transform back to the object frame.
* A hand is anything a :data:`HandBuilder` builds: a callable
  ``builder(client, context) -> HandBody``. The verifier holds the hand's base with a
  fixed constraint at the hand's reference frame and moves that frame. A net of
  spheres is built by :func:`sphere_net_hand`; an articulated hand's builder
  (:func:`geocage.grasp.closed.articulated_hand_builder`) loads its URDF, holds its
  joints at the closed angles with position control and returns its body id and
  reference frame in the same way.
"""

from __future__ import annotations

import os
import tempfile
from collections import OrderedDict
from contextlib import contextmanager
from typing import Callable, Iterator, NamedTuple, Sequence

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from geocage.digest import array_digest

# PyBullet's own collision margin for convex hulls built from mesh files (metres).
# It is added around every hull, so the object is this much "fatter" in simulation.
PYBULLET_HULL_MARGIN = 0.001


class MassProperties(NamedTuple):
    """Mass properties of a solid, in the units of its input (density given)."""

    mass: float
    center_of_mass: np.ndarray  # (3,)
    inertia: np.ndarray  # (3, 3) about the centre of mass, in the input axes


class ConvexBody(NamedTuple):
    """A dynamic compound body built from convex parts."""

    body_id: int
    mass: float  # kg
    center_of_mass: np.ndarray  # (3,) in the object frame, metres
    principal_axes: np.ndarray  # (3, 3) columns: body axes expressed in the object frame


class HandBody(NamedTuple):
    """What a hand builder returns."""

    body_id: int
    reference_position: np.ndarray  # (3,) world, metres: the point motions rotate about
    reference_orientation: np.ndarray  # (4,) xyzw, world


class HandContext(NamedTuple):
    """What a hand builder may need to know about the task."""

    metres_per_unit: float
    object_mass: float  # kg
    friction: float


HandBuilder = Callable[[int, HandContext], HandBody]


# ----------------------------------------------------------------------------- world


# PyBullet's default contact breaking threshold, m (set again on every reused world)
DEFAULT_CONTACT_BREAKING_THRESHOLD = 0.02


def connect(*, gravity: float = 9.81, time_step: float = 1.0 / 240.0,
            solver_iterations: int = 50,
            contact_breaking_threshold: float | None = None) -> int:
    """Open a private headless PyBullet world and return its client id.

    ``deterministicOverlappingPairs`` makes the broadphase pair order independent of
    memory addresses, so a task replays bit for bit. ``contact_breaking_threshold``
    (metres; None keeps PyBullet's 0.02 m) is the distance below which Bullet keeps
    contact points, touching or not: 2 cm is meant for metre-sized scenes, and with a
    5 cm object in a net of ~1000 spheres it hands the solver every sphere at every
    step (10x the run time).
    """
    client = p.connect(p.DIRECT)
    if client < 0:
        raise RuntimeError("could not connect to PyBullet in DIRECT mode")
    configure(client, gravity=gravity, time_step=time_step, solver_iterations=solver_iterations,
              contact_breaking_threshold=contact_breaking_threshold)
    return client


def configure(client: int, *, gravity: float = 9.81, time_step: float = 1.0 / 240.0,
              solver_iterations: int = 50, contact_breaking_threshold: float | None = None) -> None:
    """Empty the world and set every engine parameter this project uses (a reused world
    keeps none of its previous task's)."""
    p.resetSimulation(physicsClientId=client)
    p.setGravity(0.0, 0.0, -gravity, physicsClientId=client)
    p.setPhysicsEngineParameter(
        fixedTimeStep=time_step,
        numSubSteps=0,
        numSolverIterations=solver_iterations,
        deterministicOverlappingPairs=1,
        enableFileCaching=0,  # every shape comes from a throw-away file: nothing to reuse
        contactBreakingThreshold=(DEFAULT_CONTACT_BREAKING_THRESHOLD if contact_breaking_threshold is None
                                  else contact_breaking_threshold),
        physicsClientId=client,
    )


def disconnect(client: int) -> None:
    """Close a world opened by :func:`connect`."""
    p.disconnect(physicsClientId=client)


# worlds of this process that are connected but unused: connecting costs ~10 ms, emptying one ~1 ms
_IDLE_WORLDS: list[int] = []
_IDLE_OWNER = [os.getpid()]


@contextmanager
def simulation(**kwargs) -> Iterator[int]:
    """``with simulation(time_step=...) as client:`` an empty world configured by
    :func:`configure` (``kwargs``), emptied again on exit, always. Worlds are reused
    within a process (one per nesting level); a task in a reused world replays bit for
    bit what it does in a fresh one (tests/test_shake.py)."""
    if _IDLE_OWNER[0] != os.getpid():  # a forked child does not share its parent's worlds
        _IDLE_WORLDS.clear()
        _IDLE_OWNER[0] = os.getpid()
    client = _IDLE_WORLDS.pop() if _IDLE_WORLDS else None
    if client is None:
        client = connect(**kwargs)
    else:
        configure(client, **kwargs)
    try:
        yield client
    finally:
        try:
            p.resetSimulation(physicsClientId=client)
        except p.error:
            pass  # disconnected by the caller: nothing to return
        else:
            _IDLE_WORLDS.append(client)


def close_idle_worlds() -> None:
    """Disconnect the worlds :func:`simulation` keeps for reuse."""
    while _IDLE_WORLDS:
        p.disconnect(physicsClientId=_IDLE_WORLDS.pop())


def step(client: int) -> None:
    """Advance the world by one fixed time step."""
    p.stepSimulation(physicsClientId=client)


# ---------------------------------------------------------------------------- bodies


def convex_parts_mass_properties(parts: Sequence[tuple[np.ndarray, np.ndarray]],
                                 density: float = 1.0) -> MassProperties:
    """Mass, centre of mass and inertia of the union of convex parts.

    Each part is replaced by its convex hull; overlaps between parts are counted
    twice (CoACD's parts are cut from the mesh, so they barely overlap).

    Parameters
    ----------
    parts : list of ((k, 3) float, (m, 3) int)
        Vertices and faces of each part (faces are ignored: the hull is used).
    density : float
        Mass per unit volume, in the units of the vertices.
    """
    import trimesh

    if len(parts) == 0:
        raise ValueError("parts must hold at least one convex part, got none")
    masses, centres, inertias = [], [], []
    for vertices, _ in parts:
        hull = trimesh.convex.convex_hull(np.asarray(vertices, dtype=np.float64))
        if hull.volume <= 0.0:
            continue  # a flat sliver carries no mass
        hull.density = density
        masses.append(hull.mass)
        centres.append(hull.center_mass)
        inertias.append(hull.moment_inertia)  # about the part's centre of mass
    if not masses:
        raise ValueError("all parts have zero volume")
    masses = np.asarray(masses)
    centres = np.asarray(centres)
    total = masses.sum()
    com = (masses[:, None] * centres).sum(axis=0) / total
    offsets = centres - com
    # parallel-axis theorem: I = sum I_i + m_i (|d|^2 E - d d^T)
    shift = masses[:, None, None] * (
        np.einsum("ij,ij->i", offsets, offsets)[:, None, None] * np.eye(3)
        - offsets[:, :, None] * offsets[:, None, :]
    )
    inertia = np.sum(inertias, axis=0) + shift.sum(axis=0)
    return MassProperties(float(total), com, 0.5 * (inertia + inertia.T))


def inset_hull(vertices: np.ndarray, distance: float) -> np.ndarray | None:
    """Vertices of the convex hull of ``vertices`` with every face moved in by
    ``distance`` (by less if the hull is thinner than about two ``distance``s around
    its centroid), or None for a degenerate hull.

    PyBullet inflates every convex hull by its collision margin (the hull's Minkowski
    sum with a ball of radius PYBULLET_HULL_MARGIN); insetting the hull by the margin
    first makes the simulated part the true part again, up to rounded edges.

    vertices : (k, 3) float -> (k', 3) float or None
    """
    from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

    vertices = np.asarray(vertices, dtype=np.float64)
    try:
        equations = ConvexHull(vertices).equations.copy()  # n . x + d <= 0 inside
    except QhullError:
        return None
    interior = vertices.mean(axis=0)
    depth = -(equations[:, :3] @ interior + equations[:, 3]).max()  # centroid to nearest face
    if depth <= 0:
        return None
    # a hull thinner than two margins is inset by less (it stays a bit too fat there)
    equations[:, 3] += min(distance, 0.45 * depth)
    try:
        return HalfspaceIntersection(equations, interior).intersections
    except QhullError:
        return None


def _principal_frame(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments (3,) and right-handed principal axes (3, 3) (columns)."""
    moments, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1.0
    return moments, axes


def _hulls_obj_text(parts: Sequence[tuple[np.ndarray, np.ndarray]]) -> str:
    """One ``o`` object per hull: PyBullet turns each into a child convex hull (it
    collects the points the faces reference, so faces are written too)."""
    lines = []
    first = 1
    for index, (vertices, faces) in enumerate(parts):
        lines.append(f"o part{index}")
        lines.extend(f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in vertices)
        lines.extend(f"f {a} {b} {c}" for a, b, c in np.asarray(faces) + first)
        first += len(vertices)
    return "\n".join(lines) + "\n"


class _CompoundGeometry(NamedTuple):
    obj_text: str  # the inset hulls in the body frame, as an OBJ file
    mass: float
    center_of_mass: np.ndarray  # (3,) object frame, metres
    moments: np.ndarray  # (3,) principal moments of inertia
    axes: np.ndarray  # (3, 3) principal axes (columns) in the object frame


# compound geometry by (parts, scale, density, inset): a worker verifies many grasps of the same
# object at the same scale, and hulls, mass properties and insets are the same for each of them
_GEOMETRY_CACHE: "OrderedDict[str, _CompoundGeometry]" = OrderedDict()
_GEOMETRY_CACHE_SIZE = 32


def _compound_geometry(parts: Sequence[tuple[np.ndarray, np.ndarray]], metres_per_unit: float,
                       density: float, inset_margin: bool) -> _CompoundGeometry:
    key = array_digest(*(np.asarray(v, dtype=np.float64) for v, _ in parts),
                       extra=(float(metres_per_unit), float(density), bool(inset_margin)))
    if key in _GEOMETRY_CACHE:
        _GEOMETRY_CACHE.move_to_end(key)
        return _GEOMETRY_CACHE[key]
    import trimesh

    hulls = [trimesh.convex.convex_hull(np.asarray(v, dtype=np.float64) * metres_per_unit)
             for v, _ in parts]
    props = convex_parts_mass_properties([(h.vertices, h.faces) for h in hulls], density)
    moments, axes = _principal_frame(props.inertia)
    in_body = []
    for hull in hulls:
        inset = inset_hull(hull.vertices, PYBULLET_HULL_MARGIN) if inset_margin else None
        if inset is not None:
            hull = trimesh.convex.convex_hull(inset)
        in_body.append(((hull.vertices - props.center_of_mass) @ axes, hull.faces))
    geometry = _CompoundGeometry(_hulls_obj_text(in_body), props.mass, props.center_of_mass, moments, axes)
    _GEOMETRY_CACHE[key] = geometry
    while len(_GEOMETRY_CACHE) > _GEOMETRY_CACHE_SIZE:
        _GEOMETRY_CACHE.popitem(last=False)
    return geometry


def create_convex_body(client: int, parts: Sequence[tuple[np.ndarray, np.ndarray]], *,
                       metres_per_unit: float, density: float, friction: float,
                       inset_margin: bool = True) -> ConvexBody:
    """Create one dynamic compound body from convex parts given in object units.

    PyBullet's ``createCollisionShapeArray`` takes no vertex arrays, so the hulls go
    through a throw-away OBJ file in a private temporary folder (deleted on return);
    this is how PyBullet loads V-HACD decompositions too. Nothing is cached on disk;
    the hulls, insets and mass properties are kept in memory for the next body made
    of the same parts at the same scale (the last 32 of them).

    Parameters
    ----------
    parts : list of ((k, 3) float, (m, 3) int)
        Convex parts in object units (faces ignored).
    metres_per_unit : float
        Scale from object units to metres.
    density : float
        kg / m^3.
    friction : float
        Lateral (Coulomb) friction coefficient of the body.
    inset_margin : bool
        Inset every hull by PyBullet's collision margin (1 mm) so that the simulated
        surface is the part's own (:func:`inset_hull`); hulls thinner than two margins
        are inset less. Mass and inertia always come from the un-inset parts.
    """
    if metres_per_unit <= 0:
        raise ValueError(f"metres_per_unit must be > 0, got {metres_per_unit}")
    geometry = _compound_geometry(parts, metres_per_unit, density, inset_margin)
    orientation = Rotation.from_matrix(geometry.axes).as_quat()
    # the file stays until the body exists: without file caching, PyBullet reads it again then
    with tempfile.TemporaryDirectory(prefix="geocage_hulls_") as folder:
        path = os.path.join(folder, "hulls.obj")
        with open(path, "w") as handle:
            handle.write(geometry.obj_text)
        shape = p.createCollisionShape(p.GEOM_MESH, fileName=path, physicsClientId=client)
        if shape < 0:
            raise RuntimeError("PyBullet could not build the convex compound shape")
        body = p.createMultiBody(
            baseMass=geometry.mass,
            baseCollisionShapeIndex=shape,
            baseVisualShapeIndex=_invisible_visual(client),
            basePosition=geometry.center_of_mass.tolist(),
            baseOrientation=orientation.tolist(),
            useMaximalCoordinates=True,
            physicsClientId=client,
        )
    # mass again: for a maximal-coordinates body PyBullet 3.2 zeroes the mass when only
    # the inertia is changed (and the body then integrates to NaN)
    p.changeDynamics(body, -1, mass=geometry.mass,
                     localInertiaDiagonal=np.maximum(geometry.moments, 1e-12).tolist(),
                     physicsClientId=client)
    set_contact_properties(client, body, friction)
    return ConvexBody(body, geometry.mass, geometry.center_of_mass.copy(), geometry.axes.copy())


# PyBullet's built-in renderer turns a body without a visual shape into one made of its
# collision shapes: it reads the hulls' OBJ file a second time (16 ms for the bunny's 43 hulls)
# or tessellates every sphere of a net (0.22 s for 995). Nothing renders the simulated bodies
# (recordings and pictures draw the parts and spheres themselves), so each gets one invisible
# speck instead; it has no collision shape and does not change the simulation.
INVISIBLE_RADIUS = 1e-6  # m


def _invisible_visual(client: int) -> int:
    return p.createVisualShape(p.GEOM_SPHERE, radius=INVISIBLE_RADIUS, rgbaColor=[0.0, 0.0, 0.0, 0.0],
                               physicsClientId=client)


def _sphere_net_urdf(local: np.ndarray, radii: np.ndarray, mass: float,
                     moment: float) -> str:
    collisions = "\n".join(
        f'    <collision><origin xyz="{x:.17g} {y:.17g} {z:.17g}"/>'
        f'<geometry><sphere radius="{r:.17g}"/></geometry></collision>'
        for (x, y, z), r in zip(local, radii))
    return f"""<?xml version="1.0"?>
<robot name="sphere_net">
  <link name="net">
    <inertial><origin xyz="0 0 0"/><mass value="{mass:.17g}"/>
      <inertia ixx="{moment:.17g}" ixy="0" ixz="0" iyy="{moment:.17g}" iyz="0" izz="{moment:.17g}"/>
    </inertial>
    <visual><geometry><sphere radius="{INVISIBLE_RADIUS:g}"/></geometry>
      <material name="invisible"><color rgba="0 0 0 0"/></material></visual>
{collisions}
  </link>
</robot>
"""


def create_sphere_net_body(client: int, centres: np.ndarray, radii: np.ndarray, *,
                           mass: float, friction: float) -> int:
    """A rigid compound of spheres (metres) whose body frame sits at their centroid.

    PyBullet's ``createCollisionShapeArray`` silently keeps only the first 16 shapes
    (MAX_COMPOUND_COLLISION_SHAPES), so the net goes through a throw-away one-link URDF
    (one ``<collision>`` per sphere, no limit) in a private temporary folder.

    Parameters
    ----------
    centres : (n, 3) float
        Sphere centres, world frame, metres.
    radii : (n,) float
        Sphere radii, metres.
    mass : float
        Mass of the whole net, kg (> 0: the net is a dynamic body).
    """
    centres = np.asarray(centres, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    if centres.ndim != 2 or centres.shape[1] != 3 or len(centres) == 0:
        raise ValueError(f"centres must be (n, 3) with n > 0, got {centres.shape}")
    if radii.shape != (len(centres),) or np.any(radii <= 0):
        raise ValueError(f"radii must be ({len(centres)},) and > 0, got {radii.shape}")
    if mass <= 0:
        raise ValueError(f"mass must be > 0, got {mass}")
    origin = centres.mean(axis=0)
    local = centres - origin
    # Isotropic inertia with the net's own trace: the net is held by a constraint, a
    # sane inertia keeps the constraint well conditioned.
    moment = mass * float(np.mean(2.0 / 3.0 * np.sum(local ** 2, axis=1) + 0.4 * radii ** 2))
    with tempfile.TemporaryDirectory(prefix="geocage_net_") as folder:
        path = os.path.join(folder, "net.urdf")
        with open(path, "w") as handle:
            handle.write(_sphere_net_urdf(local, radii, mass, max(moment, 1e-12)))
        body = p.loadURDF(path, basePosition=origin.tolist(), useFixedBase=False,
                          flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
    set_contact_properties(client, body, friction)
    return body


def create_floor(client: int, height: float, friction: float) -> int:
    """A static plane z = height, normal +z."""
    shape = p.createCollisionShape(p.GEOM_PLANE, planeNormal=[0, 0, 1], physicsClientId=client)
    body = p.createMultiBody(0.0, shape, basePosition=[0.0, 0.0, height], physicsClientId=client)
    set_contact_properties(client, body, friction)
    return body


def set_contact_properties(client: int, body: int, friction: float) -> None:
    """Friction on every link, no restitution, no sleeping (a resting object must not
    freeze while the hand moves)."""
    for link in range(-1, p.getNumJoints(body, physicsClientId=client)):
        p.changeDynamics(body, link, lateralFriction=friction, restitution=0.0,
                         physicsClientId=client)
    p.changeDynamics(body, -1, activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING,
                     physicsClientId=client)


def sphere_net_hand(centres: np.ndarray, radii: np.ndarray, *,
                    mass_ratio: float = 10.0) -> HandBuilder:
    """Hand builder for a net of spheres given in object units.

    The net's reference frame is its centroid with world axes; its mass is
    ``mass_ratio`` times the object's (a heavy hand follows its constraint closely).
    """
    centres = np.asarray(centres, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)

    def build(client: int, context: HandContext) -> HandBody:
        body = create_sphere_net_body(
            client, centres * context.metres_per_unit, radii * context.metres_per_unit,
            mass=mass_ratio * context.object_mass, friction=context.friction,
        )
        position, orientation = body_pose(client, body)
        return HandBody(body, position, orientation)

    return build


# ---------------------------------------------------------------------- constraints


def hold_body(client: int, body: int, reference_position: np.ndarray,
              reference_orientation: np.ndarray, max_force: float) -> int:
    """Fix ``body`` to the world at its current pose with a JOINT_FIXED constraint.

    The constraint's child frame is the reference frame in world coordinates; moving it
    with :func:`move_hold` drags the body along. Returns the constraint id.
    """
    base_position, base_orientation = body_pose(client, body)
    # reference frame expressed in the base's (inertial) frame
    inverse_position, inverse_orientation = p.invertTransform(
        base_position.tolist(), base_orientation.tolist())
    local_position, local_orientation = p.multiplyTransforms(
        inverse_position, inverse_orientation,
        np.asarray(reference_position).tolist(), np.asarray(reference_orientation).tolist())
    constraint = p.createConstraint(
        parentBodyUniqueId=body, parentLinkIndex=-1,
        childBodyUniqueId=-1, childLinkIndex=-1,
        jointType=p.JOINT_FIXED, jointAxis=[0, 0, 0],
        parentFramePosition=local_position, parentFrameOrientation=local_orientation,
        childFramePosition=np.asarray(reference_position).tolist(),
        childFrameOrientation=np.asarray(reference_orientation).tolist(),
        physicsClientId=client,
    )
    p.changeConstraint(constraint, maxForce=max_force, physicsClientId=client)
    return constraint


def move_hold(client: int, constraint: int, position: np.ndarray, orientation: np.ndarray,
              max_force: float) -> None:
    """Set the world pose the held reference frame is driven to."""
    p.changeConstraint(constraint, jointChildPivot=np.asarray(position).tolist(),
                       jointChildFrameOrientation=np.asarray(orientation).tolist(),
                       maxForce=max_force, physicsClientId=client)


# ------------------------------------------------------------------------- queries


def total_mass(client: int, *bodies: int) -> float:
    """Summed mass (kg) of every link of the bodies, base included."""
    return float(sum(p.getDynamicsInfo(body, link, physicsClientId=client)[0]
                     for body in bodies for link in range(-1, p.getNumJoints(body, physicsClientId=client))))


def body_pose(client: int, body: int) -> tuple[np.ndarray, np.ndarray]:
    """World pose of the body's base (inertial) frame: position (3,), quaternion (4,)."""
    position, orientation = p.getBasePositionAndOrientation(body, physicsClientId=client)
    return np.asarray(position), np.asarray(orientation)


def object_frame_pose(client: int, body: ConvexBody) -> tuple[np.ndarray, np.ndarray]:
    """World pose of the object frame (origin = bounding-sphere centre, metres)."""
    position, orientation = body_pose(client, body.body_id)
    world_body = Rotation.from_quat(orientation)
    world_object = world_body * Rotation.from_matrix(body.principal_axes).inv()
    return position - world_object.apply(body.center_of_mass), world_object.as_quat()


def frame_pose_in_body(client: int, body: int, position: np.ndarray,
                       orientation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A world pose expressed in the body's base frame (constant for a rigid frame)."""
    base_position, base_orientation = body_pose(client, body)
    inverse = p.invertTransform(base_position.tolist(), base_orientation.tolist())
    local = p.multiplyTransforms(inverse[0], inverse[1], np.asarray(position).tolist(),
                                 np.asarray(orientation).tolist())
    return np.asarray(local[0]), np.asarray(local[1])


def frame_pose_in_world(client: int, body: int, local_position: np.ndarray,
                        local_orientation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`frame_pose_in_body` for the body's current pose."""
    base_position, base_orientation = body_pose(client, body)
    world = p.multiplyTransforms(base_position.tolist(), base_orientation.tolist(),
                                 np.asarray(local_position).tolist(),
                                 np.asarray(local_orientation).tolist())
    return np.asarray(world[0]), np.asarray(world[1])


def in_contact(client: int, body_a: int, body_b: int, tolerance: float = 0.0) -> bool:
    """True if the last step left a contact point between the bodies with a distance of
    at most ``tolerance`` (m). Bullet also keeps points that are near but apart (up to
    the contact breaking threshold); those do not count."""
    points = p.getContactPoints(bodyA=body_a, bodyB=body_b, physicsClientId=client)
    return any(point[8] <= tolerance for point in points)


def closest_distance(client: int, body_a: int, body_b: int, start: float) -> float:
    """Signed distance (m) between two bodies (negative = penetration).

    PyBullet only reports pairs closer than a query radius, so the radius starts at
    ``start`` and doubles until something is found; it is bounded by the diagonal of
    the bodies' joint bounding box, which no distance can exceed.
    """
    low_a, high_a = aabb(client, body_a)
    low_b, high_b = aabb(client, body_b)
    bound = float(np.linalg.norm(np.maximum(high_a, high_b) - np.minimum(low_a, low_b)))
    if not np.isfinite(bound):
        raise FloatingPointError("a body's pose is not finite: the simulation blew up")
    radius = max(start, 1e-6)
    while True:
        points = p.getClosestPoints(body_a, body_b, radius, physicsClientId=client)
        if points:
            return float(min(point[8] for point in points))
        if radius > bound:
            return bound  # unreachable in exact arithmetic; a safe upper bound
        radius *= 4.0


def aabb(client: int, body: int) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds (lower (3,), upper (3,)) over every link of a body."""
    lows, highs = [], []
    for link in range(-1, p.getNumJoints(body, physicsClientId=client)):
        low, high = p.getAABB(body, link, physicsClientId=client)
        lows.append(low)
        highs.append(high)
    return np.min(lows, axis=0), np.max(highs, axis=0)
