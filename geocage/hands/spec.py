"""Articulated robot hands described in data (paper Section IV-D, Fig. 6).

Each hand is one YAML file under ``data/hands/`` (links, joints, limits, preshapes).
This module holds the file's models and what a hand is once loaded: the pydantic
models of a hand file, :class:`JointSpec` and :class:`HandSpec`, the couplings, and
the shared helpers of the hand modules. :func:`geocage.hands.library.load_hand`
validates a file into a :class:`HandSpec` (a URDF hand through
:mod:`geocage.hands.urdf`) and :func:`geocage.hands.model.hand_urdf` turns that into
the URDF text PyBullet loads. Nothing about a particular hand is written in code.

Units and frames
----------------
* Every length in a hand file is a fraction of the finger length ``F_l`` (= the
  geodesic-ball radius r), so a hand has the size of the experiment it is used in;
  :func:`geocage.hands.model.hand_urdf` multiplies them by ``finger_length`` (metres). Angles are
  degrees in the files and radians everywhere in code.
* The hand frame is the palm frame: origin at the centre of the palm's front face,
  +z the palm normal pointing *at* the object, +x the direction of the stretched
  fingers that must lie across the major axis of an S1 ball.
* A finger is a chain of segments. A segment has a joint at its root and a box
  from the root along its own +x (``length`` x ``width`` along y x ``thickness``
  along z, centred on the x axis). The next segment's root sits ``length`` along x
  unless ``offset`` says otherwise. The default joint axis is (0, -1, 0): a positive
  angle turns the segment's +x towards its +z, i.e. *positive angles close the
  finger* towards the side the finger's +z faces.
* A finger's ``mount`` places its root frame in the palm frame, either by ``xyz``
  or by ``radius`` / ``azimuth_deg`` / ``height`` (x = r cos a, y = r sin a,
  z = height), with URDF fixed-axis ``rpy_deg``.

Other file keys: ``mass_kg`` (the whole hand, kg) and ``joint_torque_nm`` (each joint
motor's torque limit by segment name, N m, with a ``default``: what holds the closed
angles in the caging test; a real hand's datasheet values, a stated choice for the
others), ``approach`` (``palm`` or ``any_link``, overriding ``synthesize.hand.approach``
for this hand), ``cages`` (which of S2 / S1 the hand is used for), ``couplings``
(a follower joint driven by a leader joint: ``follower = multiplier x leader``;
PyBullet ignores URDF ``<mimic>``, so the code applies it), ``preshapes`` (joint
angles per cage before closing; joints not named are 0), ``extends`` +
``keep_fingers`` (a hand made of some fingers of another hand, e.g. the 2-finger
hand from the hexapus). ``closes: false`` marks a joint that autoclose leaves at
its preshape angle (the SDH's finger rotation, the anthropomorphic palm joint).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Optional

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

HANDS_DIR = Path(__file__).resolve().parents[2] / "data" / "hands"
HAND_NAMES = ("hexapus", "two_finger", "schunk_sdh", "anthropomorphic")
CAGES = ("S2", "S1")


class HandSpecError(ValueError):
    """A hand file is missing, malformed or inconsistent; the message names the file
    and the key."""


# ------------------------------------------------------------------ file schema

Vector3 = tuple[float, float, float]
Colour = tuple[float, float, float, float]


class StrictModel(BaseModel):
    """A hand file's mapping: unknown keys are errors, and the parsed model is immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class SegmentFile(StrictModel):
    name: str = Field(min_length=1)
    joint: Literal["revolute", "fixed"] = "revolute"
    axis: Vector3 = (0.0, -1.0, 0.0)  # in the segment's frame; default: positive closes
    limits_deg: Optional[tuple[float, float]] = None  # required for a revolute joint
    closes: Optional[bool] = None  # autoclose moves it; default True for revolute
    offset: Optional[Vector3] = None  # root position in the previous segment's frame
    length: float = Field(gt=0)
    width: float = Field(gt=0)
    thickness: float = Field(gt=0)
    colour: Optional[Colour] = None

    @model_validator(mode="after")
    def _joint_fields(self):
        if self.joint == "revolute":
            if self.limits_deg is None:
                raise ValueError("a revolute joint needs limits_deg: [lower, upper]")
            if self.limits_deg[0] > self.limits_deg[1]:
                raise ValueError(f"limits_deg lower > upper: {list(self.limits_deg)}")
            if np.linalg.norm(self.axis) < 1e-9:
                raise ValueError("axis must be non-zero")
        else:
            if self.limits_deg is not None or self.closes:
                raise ValueError("a fixed joint takes no limits_deg and does not close")
        return self


class MountFile(StrictModel):
    xyz: Optional[Vector3] = None
    radius: Optional[float] = Field(default=None, ge=0)
    azimuth_deg: Optional[float] = None
    height: float = 0.0
    rpy_deg: Vector3 = (0.0, 0.0, 0.0)

    @model_validator(mode="after")
    def _one_position(self):
        polar = self.radius is not None or self.azimuth_deg is not None
        if (self.xyz is None) == (not polar):
            raise ValueError("give either xyz or radius + azimuth_deg (+ height)")
        if polar and (self.radius is None or self.azimuth_deg is None):
            raise ValueError("radius and azimuth_deg go together")
        if self.xyz is not None and self.height != 0.0:
            raise ValueError("height is only for radius + azimuth_deg mounts")
        return self

    def position(self) -> np.ndarray:
        if self.xyz is not None:
            return np.asarray(self.xyz, dtype=np.float64)
        angle = np.radians(self.azimuth_deg)
        return np.array([self.radius * np.cos(angle), self.radius * np.sin(angle), self.height])


class FingerFile(StrictModel):
    name: str = Field(min_length=1)
    model: str
    mount: MountFile


class PalmFile(StrictModel):
    shape: Literal["cylinder", "box"]
    radius: Optional[float] = Field(default=None, gt=0)  # cylinder
    length: Optional[float] = Field(default=None, gt=0)  # box, along x
    width: Optional[float] = Field(default=None, gt=0)  # box, along y
    thickness: float = Field(gt=0)  # along z, behind the front face
    colour: Optional[Colour] = None

    @model_validator(mode="after")
    def _dimensions(self):
        if self.shape == "cylinder" and (self.radius is None or self.length or self.width):
            raise ValueError("a cylinder palm takes radius and thickness")
        if self.shape == "box" and (self.radius is not None or not self.length or not self.width):
            raise ValueError("a box palm takes length, width and thickness")
        return self


class CouplingFile(StrictModel):
    leader: str
    follower: str
    multiplier: float = 1.0


class HandFileHeader(StrictModel):
    """The keys every hand file starts with, link-list (:class:`HandFile`) and URDF
    (geocage.hands.urdf.UrdfHandFile) alike; their fields come first in both."""

    name: str
    description: str = ""
    sources: list[str] = []


class HandFile(HandFileHeader):
    """A link-list hand file (module doc), after ``extends`` is resolved."""

    cages: list[Literal["S2", "S1"]] = Field(min_length=1)
    mass_kg: float = Field(gt=0)  # the whole hand, spread over its links by volume
    # motor torque limit (N m) of each joint, by segment name ("default" for the rest): what
    # holds the closed angles in the caging test
    joint_torque_nm: dict[str, float] = Field(min_length=1)
    # how this hand approaches, overriding synthesize.hand.approach (geocage/grasp/closing.py)
    approach: Optional[Literal["palm", "any_link"]] = None
    palm: PalmFile
    finger_colour: Optional[Colour] = None
    finger_models: dict[str, list[SegmentFile]]
    fingers: list[FingerFile] = Field(min_length=1)
    couplings: list[CouplingFile] = []
    preshapes: dict[Literal["S2", "S1"], dict[str, float]]


# ------------------------------------------------------------------- the spec


@dataclass(frozen=True)
class JointSpec:
    """One URDF joint (revolute or fixed) and the segment link after it."""

    name: str  # "<finger>_<segment>"; the link is "<name>_link"
    finger: str
    parent: str  # parent link name
    origin_xyz: np.ndarray  # (3,) in F_l, in the parent link's frame
    origin_rpy: np.ndarray  # (3,) rad, URDF fixed-axis roll-pitch-yaw
    kind: str  # "revolute" | "fixed"
    axis: np.ndarray  # (3,) unit, in the joint frame
    lower: float  # rad (0 for fixed)
    upper: float
    closes: bool  # moved by autoclose
    length: float  # segment box, in F_l
    width: float
    thickness: float
    colour: tuple
    max_torque: float = 0.0  # N m (N for a prismatic joint), the motor's limit
    child: str = ""  # the child link's name; "" = "<name>_link" (link-list hands)

    @property
    def link(self) -> str:
        """Name of the link this joint moves."""
        return self.child or f"{self.name}_link"


@dataclass(frozen=True)
class HandSpec:
    """A validated hand: joints in URDF order, couplings and preshapes (radians)."""

    name: str
    path: Path
    description: str
    sources: tuple
    cages: tuple
    palm: Optional[PalmFile]  # None for a URDF hand
    fingers: tuple  # finger names in file order
    joints: tuple  # JointSpec, URDF order (a finger's segments root to tip)
    couplings: dict  # follower -> (leader, multiplier)
    preshapes: dict  # cage -> {revolute joint name: angle (rad)}, followers included
    mass: float = 1.0  # kg, the whole hand
    approach: Optional[str] = None  # overrides synthesize.hand.approach
    model: object = None  # geocage.hands.urdf.UrdfModel for a hand from a URDF, else None

    def joint(self, name: str) -> JointSpec:
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise KeyError(f"hand {self.name!r} has no joint {name!r}")

    def finger_joints(self, finger: str) -> list[JointSpec]:
        return [joint for joint in self.joints if joint.finger == finger]

    def closing_joints(self, finger: str) -> list[JointSpec]:
        """The joints autoclose moves, proximal first."""
        return [joint for joint in self.finger_joints(finger) if joint.closes]

    def ancestors(self, name: str) -> list[JointSpec]:
        """The joints between the palm and this joint, palm first."""
        by_link = {joint.link: joint for joint in self.joints}
        out = []
        parent = by_link.get(self.joint(name).parent)
        while parent is not None:
            out.append(parent)
            parent = by_link.get(parent.parent)
        return out[::-1]

    def moved_joints(self, name: str) -> list[str]:
        """The joints whose links move when this joint moves: its own, every joint below it,
        and (for a coupling leader) each follower with the joints below that; own first."""
        out: list[str] = []

        def add(start: str) -> None:
            stack = [start]
            while stack:
                current = stack.pop(0)
                if current in out:
                    continue
                out.append(current)
                link = self.joint(current).link
                stack[:0] = [joint.name for joint in self.joints if joint.parent == link]

        add(name)
        for follower, (leader, _) in self.couplings.items():
            if leader == name:
                add(follower)
        return out

    def driving_joints(self, finger: str) -> list[JointSpec]:
        """The joints that close a finger: its own closing joints, or (a finger that only
        follows, as a parallel gripper's second jaw) the closing leaders of its joints."""
        own = self.closing_joints(finger)
        if own:
            return own
        leaders = []
        for joint in self.finger_joints(finger):
            leader = self.couplings.get(joint.name, (None, 0))[0]
            if leader is not None and self.joint(leader).closes and leader not in [j.name for j in leaders]:
                leaders.append(self.joint(leader))
        return leaders

    @property
    def revolute_joints(self) -> list[str]:
        """Every joint that moves (revolute, or prismatic in a URDF hand; coupling followers
        included), URDF order."""
        return [joint.name for joint in self.joints if joint.kind != "fixed"]

    @property
    def dof(self) -> int:
        """Independent degrees of freedom (revolute joints minus followers)."""
        return len(movable_joints(self))


def movable_joints(spec: HandSpec) -> list[str]:
    """Names of the hand's degrees of freedom: the revolute joints that are not driven
    by a coupling, in URDF order (SDH: 7; its coupled eighth URDF joint is left out)."""
    return [name for name in spec.revolute_joints if name not in spec.couplings]


def apply_couplings(spec: HandSpec, angles: dict) -> dict:
    """Fill in coupling followers: ``follower = multiplier x leader`` (radians).

    angles : {joint name: angle} for the hand's degrees of freedom -> a new dict with
    every revolute joint (missing DOFs are 0).
    """
    full = {name: float(angles.get(name, 0.0)) for name in spec.revolute_joints}
    for follower, (leader, multiplier) in spec.couplings.items():
        if follower in angles and abs(angles[follower] - multiplier * full[leader]) > 1e-9:
            raise ValueError(f"{follower} is coupled to {leader} (x{multiplier}); "
                             f"do not set it on its own")
        full[follower] = multiplier * full[leader]
    return full


# --------------------------------------------------------------------- loading


# parsed hand files by (path, text): verify and synthesize load the same few hands for every task
_PARSED: dict[tuple[str, str], object] = {}


def read_yaml(path: Path) -> dict:
    """The mapping a hand file holds (a deep copy of the parse cached by path and text).

    Raises HandSpecError if the file is missing, not YAML or not a mapping.
    """
    if not path.is_file():
        raise HandSpecError(f"{path}: no such hand file")
    text = path.read_text()
    key = (str(path), text)
    if key not in _PARSED:
        try:
            _PARSED[key] = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
        except yaml.YAMLError as error:
            raise HandSpecError(f"{path}: not valid YAML: {error}") from None
        if len(_PARSED) > 64:
            _PARSED.pop(next(iter(_PARSED)))
    data = copy.deepcopy(_PARSED[key])
    if not isinstance(data, dict):
        raise HandSpecError(f"{path}: expected a mapping of keys, got {type(data).__name__}")
    return data


def resolve_extends(path: Path, data: dict, seen: tuple = ()) -> dict:
    """Merge ``extends: other`` (keys of this file win) and apply ``keep_fingers``."""
    if "extends" not in data:
        if "keep_fingers" in data:
            raise HandSpecError(f"{path}: keep_fingers: only valid together with extends")
        return data
    parent_name = data["extends"]
    if not isinstance(parent_name, str):
        raise HandSpecError(f"{path}: extends: expected a hand name, got {parent_name!r}")
    parent_path = path.parent / f"{parent_name}.yaml"
    if parent_path in seen:
        raise HandSpecError(f"{path}: extends: cycle through {parent_name!r}")
    parent = resolve_extends(parent_path, read_yaml(parent_path), seen + (path,))
    merged = dict(parent)
    merged.update({key: value for key, value in data.items()
                   if key not in ("extends", "keep_fingers")})
    keep = data.get("keep_fingers")
    if keep is not None:
        names = [finger.get("name") for finger in parent.get("fingers", [])
                 if isinstance(finger, dict)]
        missing = [name for name in keep if name not in names]
        if missing:
            raise HandSpecError(f"{path}: keep_fingers: {parent_name} has no finger(s) "
                                f"{missing}; it has {names}")
        merged["fingers"] = [finger for finger in parent["fingers"] if finger["name"] in keep]
    return merged


def format_errors(path: Path, error: ValidationError) -> str:
    """A pydantic ValidationError as lines ``"<file>: <key>: <message>"``."""
    lines = []
    for item in error.errors():
        key = ".".join(str(part) for part in item["loc"]) or "(top level)"
        lines.append(f"{path}: {key}: {item['msg']}")
    return "\n".join(lines)


def fail_hand_file(path: Path, key: str, message: str):
    """Raise HandSpecError ``"<file>: <key>: <message>"``."""
    raise HandSpecError(f"{path}: {key}: {message}")


# ------------------------------------------------------------------------ URDF


def box_inertia(mass: float, size: np.ndarray) -> np.ndarray:
    """(3,) principal inertia (kg m^2) of a solid box: mass (kg), size (3,) edge lengths (m)."""
    x, y, z = size
    return mass / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])


def cylinder_inertia(mass: float, radius: float, height: float) -> np.ndarray:
    """(3,) principal inertia (kg m^2) of a solid cylinder along z: mass (kg), radius and
    height (m)."""
    side = mass * (3 * radius * radius + height * height) / 12.0
    return np.array([side, side, 0.5 * mass * radius * radius])


def vec_text(values) -> str:
    """Numbers as URDF attribute text: space-separated, 10 significant digits."""
    return " ".join(f"{float(v):.10g}" for v in values)


def link_xml(name: str, geometry: str, origin: np.ndarray, mass: float,
             inertia: np.ndarray, colour) -> str:
    """URDF ``<link>`` text with one geometry (visual and collision) at ``origin`` (3,) m,
    ``mass`` kg, diagonal ``inertia`` (3,) kg m^2 (floored at 1e-12) and ``colour`` rgba."""
    ixx, iyy, izz = np.maximum(inertia, 1e-12)
    return f"""  <link name="{name}">
    <inertial><origin xyz="{vec_text(origin)}"/><mass value="{mass:.10g}"/>
      <inertia ixx="{ixx:.10g}" ixy="0" ixz="0" iyy="{iyy:.10g}" iyz="0" izz="{izz:.10g}"/></inertial>
    <visual><origin xyz="{vec_text(origin)}"/><geometry>{geometry}</geometry>
      <material name="{name}_colour"><color rgba="{vec_text(colour)}"/></material></visual>
    <collision><origin xyz="{vec_text(origin)}"/><geometry>{geometry}</geometry></collision>
  </link>"""


def chain_reach(spec: HandSpec, joint_name: str, finger_length: float) -> float:
    """Upper bound (metres) on the distance from a joint's origin to any point of the
    segments it moves (its own and all distal ones): a rotation by dq moves no point of
    them by more than ``reach * |dq|``.
    """
    if spec.model is not None:
        return spec.model.reach.get(joint_name, 0.0) * finger_length  # 0 for a fixed joint
    finger = spec.joint(joint_name).finger
    chain = spec.finger_joints(finger)
    start = [joint.name for joint in chain].index(joint_name)
    reach, travelled = 0.0, 0.0
    for index in range(start, len(chain)):
        joint = chain[index]
        if index > start:
            travelled += float(np.linalg.norm(joint.origin_xyz))
        corner = float(np.sqrt(joint.length ** 2 + (joint.width / 2) ** 2
                               + (joint.thickness / 2) ** 2))
        reach = max(reach, travelled + corner)
    return reach * finger_length
