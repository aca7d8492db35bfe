"""Hands from URDF files: any gripper a robot description ships, as a :class:`geocage.hands.spec.HandSpec`.

A hand file in ``data/hands/`` that has a ``urdf:`` key describes a hand by a URDF
(a path relative to the hand file, an absolute path, or ``pkg:PACKAGE/...`` for a file
inside an installed package, as ``objects:`` take them) plus what a URDF does not say::

    name: panda_hand
    urdf: pkg:pybullet_data/franka_panda/panda.urdf
    root_link: panda_hand          # the palm: the hand is the subtree below this link
    frame: {xyz: [0, 0, 0.0584], rpy_deg: [0, 0, 90]}   # the hand frame in root_link's frame (m)
    finger_length_m: 0.0538        # the real hand's F_l: its geometry is scaled by F_l / this
    cages: [S2, S1]
    mass_kg: 0.73
    fingers: {left: [panda_finger_joint1], right: [panda_finger_joint2]}
    closing: {panda_finger_joint1: -1}   # the joints autoclose moves, and the sign that closes
    preshapes: {S2: {panda_finger_joint1: open}, S1: {panda_finger_joint1: open}}

Keys
----
``frame``
    The hand frame of geocage.hands.spec (origin on the palm's front face, +z the approach
    direction, +x the direction across which the fingers close, i.e. across an S1 ball's
    axis), as ``xyz`` (metres) and ``rpy_deg`` (URDF fixed-axis roll, pitch, yaw) in
    ``root_link``'s frame. The written URDF's base link ``palm`` *is* this frame.
``fingers``
    Finger name -> the joints whose child links make the finger (closing joints proximal
    first; a joint's fixed descendants belong to its finger unless listed elsewhere).
    Links on no finger are part of the palm.
``closing``
    Joint -> +1 or -1, the direction of the URDF joint value that closes. The written URDF
    flips the axis (and limits) of a -1 joint, so that everywhere in this project a
    positive step closes (geocage.grasp.closing). Each closing joint needs URDF limits.
``couplings``
    ``[{leader, follower, multiplier}]`` in URDF values (``follower = multiplier x
    leader``); default: the URDF's ``<mimic>`` tags (an offset other than 0 is an error).
    A closing joint may lead followers on other fingers (the Panda's second finger, the
    xArm's linkage): autoclose moves them with it and stops it when any of them touches.
``preshapes``
    Cage -> {joint: value}: degrees for a revolute joint, metres of the URDF for a
    prismatic one, or ``open`` / ``closed`` for the limit that opens / closes.
``joint_effort``
    Joint -> motor limit (N m, or N for a prismatic joint) for ``verify.finger_motors: spec``;
    default: the URDF's ``effort``.
``collision``
    Link -> ``hull`` or ``parts``: a mesh is used as its convex hull, or split into convex
    parts by CoACD (``decompose``: threshold, resolution). Default ``parts`` for links on a
    finger and ``hull`` for the palm. A mesh whose hull holds nearly only it (volume ratio
    >= 0.95) is its own hull either way.
``colour``, ``finger_colour``, ``approach``, ``description``, ``sources``
    As in the link-list hand files.

Units: every length in the spec is a fraction of ``F_l`` (= the real hand's
``finger_length_m``), so a URDF hand has the size of the experiment it is used in, as
the link-list hands. A prismatic joint's value is a fraction of ``F_l`` too: its URDF
axis is written with length ``F_l`` (PyBullet does not normalise a prismatic axis), so a
step of a joint moves the same as a revolute fingertip step of the same size.
The URDF's inertial tags are not used: the links share ``mass_kg`` in proportion to
their convex volume, with the inertia of their bounding box.

Convex parts are cached on disk (``GEOCAGE_HAND_CACHE``, default
``data/derived/hand_parts/``) by the mesh file's content and the CoACD settings, as
``.npz`` files written atomically; the scaled parts PyBullet loads are OBJ files named by
their content in ``meshes/`` there (a viewer reads them back, :func:`read_obj`).
"""

from __future__ import annotations

import functools
import hashlib
import os
import uuid
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Literal, Optional, Union

import numpy as np
from pydantic import Field, ValidationError
from scipy.spatial.transform import Rotation

from geocage.hands.spec import (Colour, CouplingFile, HandFileHeader, HandSpec, HandSpecError, JointSpec, StrictModel,
                                Vector3, apply_couplings, box_inertia, fail_hand_file, format_errors, vec_text)

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_CACHE = ROOT / "data" / "derived" / "hand_parts"
HULL_RATIO = 0.95  # a mesh filling this share of its hull is used as its hull


class FrameFile(StrictModel):
    xyz: Vector3 = (0.0, 0.0, 0.0)
    rpy_deg: Vector3 = (0.0, 0.0, 0.0)


class DecomposeFile(StrictModel):
    threshold: float = Field(0.1, gt=0, le=1)
    resolution: int = Field(500, ge=100)


class UrdfHandFile(HandFileHeader):
    """A ``urdf:`` hand file (module doc)."""

    urdf: str
    root_link: str
    frame: FrameFile = FrameFile()
    finger_length_m: float = Field(gt=0)
    cages: list[Literal["S2", "S1"]] = Field(min_length=1)
    mass_kg: float = Field(gt=0)
    fingers: dict[str, list[str]] = Field(min_length=1)
    closing: dict[str, Literal[1, -1]] = Field(min_length=1)
    couplings: Optional[list[CouplingFile]] = None
    preshapes: dict[Literal["S2", "S1"], dict[str, Union[float, Literal["open", "closed"]]]]
    joint_effort: dict[str, float] = {}
    collision: dict[str, Literal["hull", "parts"]] = {}
    decompose: DecomposeFile = DecomposeFile()
    approach: Optional[Literal["palm", "any_link"]] = None
    colour: Optional[Colour] = None
    finger_colour: Optional[Colour] = None


# ------------------------------------------------------------------ geometry


@dataclass(frozen=True)
class Shape:
    """One collision element of a link, in the link's frame, lengths in F_l.

    kind : "box" | "cylinder" | "sphere" | "mesh"; transform : (4, 4) element frame in
    the link frame; size : box (x, y, z), cylinder (radius, length), sphere (radius,);
    parts : for a mesh, convex parts as ((n, 3) vertices in the element frame, (m, 3) faces)."""

    kind: str
    transform: np.ndarray
    size: tuple = ()
    parts: tuple = ()

    def points(self) -> np.ndarray:
        """(n, 3) points in the link frame whose convex hull holds the shape."""
        if self.kind == "mesh":
            local = np.concatenate([v for v, _ in self.parts])
        else:
            if self.kind == "box":
                half = np.asarray(self.size) / 2
            elif self.kind == "cylinder":
                half = np.array([self.size[0], self.size[0], self.size[1] / 2])
            else:
                half = np.full(3, self.size[0])
            local = np.array(np.meshgrid(*[(-h, h) for h in half])).reshape(3, -1).T
        return local @ self.transform[:3, :3].T + self.transform[:3, 3]

    def volume(self) -> float:
        if self.kind == "box":
            return float(np.prod(self.size))
        if self.kind == "cylinder":
            return float(np.pi * self.size[0] ** 2 * self.size[1])
        if self.kind == "sphere":
            return float(4.0 / 3.0 * np.pi * self.size[0] ** 3)
        import trimesh

        return float(sum(trimesh.Trimesh(v, f, process=False).convex_hull.volume for v, f in self.parts))


@dataclass(frozen=True)
class UrdfModel:
    """The selected, re-framed and normalised URDF subtree: what :func:`model_urdf` writes.

    links : {link name: tuple of Shape} (the root is ``palm``); colours : {link: rgba};
    reach : {moving joint: bound (F_l per unit of the joint's value) on how far any point it
    moves goes per unit step, followers included}; volumes : {link: F_l^3}. The joints
    themselves are the HandSpec's (geocage.hands.spec.JointSpec, in the order written)."""

    source: Path
    links: dict
    colours: dict
    reach: dict
    volumes: dict


def _transform(xyz, rpy) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("xyz", np.asarray(rpy, dtype=np.float64)).as_matrix()
    out[:3, 3] = np.asarray(xyz, dtype=np.float64)
    return out


def _origin(element) -> np.ndarray:
    origin = None if element is None else element.find("origin")
    if origin is None:
        return np.eye(4)
    return _transform([float(v) for v in origin.get("xyz", "0 0 0").split()],
                      [float(v) for v in origin.get("rpy", "0 0 0").split()])


def _xyz_rpy(transform: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position and URDF roll-pitch-yaw of a (4, 4) transform (at pitch +-90 deg scipy warns
    of gimbal lock and sets the yaw to 0: the angles still give the same rotation)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        rpy = Rotation.from_matrix(transform[:3, :3]).as_euler("xyz")
    return transform[:3, 3].copy(), rpy


# ------------------------------------------------------------------ files


def resolve_urdf(value: str, hand_path: Path, fail) -> Path:
    """The URDF file a hand file's ``urdf:`` names (relative to the hand file, absolute, or pkg:)."""
    from geocage.mesh.objects import PackageNotInstalled, resolve_path

    try:
        path = resolve_path(value, hand_path.parent)
    except PackageNotInstalled as error:
        fail("urdf", str(error))
    if not path.is_file():
        fail("urdf", f"no such file {path}")
    return path


def resolve_mesh(filename: str, urdf_path: Path) -> Path | None:
    """A URDF mesh file name as a path: ``package://PKG/rest`` is looked up as PKG/rest in the
    URDF's folder and up to four folders above it, then as rest beside the URDF; ``file://``
    and relative names are taken from the URDF's folder. None if nothing exists."""
    folder = urdf_path.parent
    candidates = []
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        for parent in [folder, *list(folder.parents)[:4]]:
            candidates.append(parent / rest)
        candidates.append(folder / rest.partition("/")[2])
    else:
        name = filename[len("file://"):] if filename.startswith("file://") else filename
        candidates.append(Path(name) if Path(name).is_absolute() else folder / name)
    return next((c for c in candidates if c.is_file()), None)


def _cache_folder() -> Path:
    return Path(os.environ.get("GEOCAGE_HAND_CACHE", DEFAULT_CACHE))


_PARTS: dict[tuple, tuple] = {}


def convex_parts(path: Path, mode: str, threshold: float, resolution: int) -> tuple:
    """Convex parts ((n, 3) vertices, (m, 3) faces) of a mesh file in its own units: its hull,
    or CoACD's parts (cached on disk and in the process by the file's content and settings)."""
    import trimesh

    data = path.read_bytes()
    digest = hashlib.sha256(data).hexdigest()
    key = (digest, mode, float(threshold), int(resolution))
    if key in _PARTS:
        return _PARTS[key]
    mesh = trimesh.load(path, force="mesh", process=True)
    if len(mesh.faces) == 0:
        raise ValueError(f"{path}: no faces")
    hull = mesh.convex_hull
    filled = mesh.is_watertight and hull.volume > 0 and mesh.volume / hull.volume >= HULL_RATIO
    if mode == "hull" or filled:
        parts = ((np.asarray(hull.vertices, dtype=np.float64), np.asarray(hull.faces, dtype=np.int64)),)
    else:
        cache = _cache_folder() / f"{digest[:24]}_{threshold:g}_{resolution}.npz"
        if cache.is_file():
            with np.load(cache, allow_pickle=False) as stored:
                count = int(stored["count"])
                parts = tuple((stored[f"v{i}"], stored[f"f{i}"]) for i in range(count))
        else:
            import coacd

            coacd.set_log_level("error")
            found = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)),
                                    threshold=threshold, preprocess_mode="auto", preprocess_resolution=30,
                                    resolution=resolution, mcts_nodes=8, mcts_iterations=40, mcts_max_depth=2,
                                    max_ch_vertex=48, seed=0)
            parts = tuple((np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)) for v, f in found)
            cache.parent.mkdir(parents=True, exist_ok=True)
            tmp = cache.parent / f".{cache.stem}.{os.getpid()}.{uuid.uuid4().hex[:8]}.npz"
            arrays = {"count": np.array(len(parts))}
            for i, (v, f) in enumerate(parts):
                arrays[f"v{i}"], arrays[f"f{i}"] = v, f
            np.savez(tmp, **arrays)
            os.replace(tmp, cache)
    _PARTS[key] = parts
    return parts


# ------------------------------------------------------------------ loading


def file_digest(path: Path, data: dict) -> str:
    """sha256 over the URDF and every mesh file it names (what a cached grasp depends on)."""
    fail = functools.partial(fail_hand_file, path)
    urdf = resolve_urdf(data["urdf"], path, fail)
    digest = hashlib.sha256(urdf.read_bytes())
    for mesh in ET.parse(urdf).getroot().iter("mesh"):
        found = resolve_mesh(mesh.get("filename", ""), urdf)
        if found is not None:
            digest.update(found.read_bytes())
    return digest.hexdigest()


def load_urdf_hand(path: Path, data: dict):
    """Validate a ``urdf:`` hand file into a HandSpec (module doc). Raises HandSpecError
    naming the file and the key."""
    tree = _read_urdf_tree(path, data)
    hand = tree.hand
    _check_closing(tree)
    finger_of = _finger_of(tree)
    # couplings (URDF values), then signs that make every closing joint close positively
    couplings = _urdf_couplings(tree)
    sign = {name: float(hand.closing.get(name, 1)) for name in tree.by_name}

    scale = 1.0 / hand.finger_length_m  # metres of the URDF -> F_l
    frame = _transform(hand.frame.xyz, np.radians(hand.frame.rpy_deg))
    to_hand = np.linalg.inv(frame)
    name_of = _link_names(tree)
    shapes, colours = _link_shapes(tree, finger_of, name_of, to_hand, scale)
    joints = [_joint_spec(tree, joint, finger_of, name_of, colours, sign, to_hand, scale) for joint in tree.chosen]
    for key, name in [("joint_effort", n) for n in hand.joint_effort]:
        tree.known(f"{key}.{name}", name)
    normalised = {follower: (leader, sign[follower] * sign[leader] * multiplier)
                  for follower, (leader, multiplier) in couplings.items()}

    reach = _reach(joints, shapes, normalised)
    volumes = {link: sum(shape.volume() for shape in items) for link, items in shapes.items()}
    model = UrdfModel(source=tree.urdf_path, links=shapes, colours=colours, reach=reach, volumes=volumes)
    fingers = tuple(hand.fingers)
    for cage in hand.cages:
        if cage not in hand.preshapes:
            tree.fail("preshapes", f"no preshape for cage {cage!r} listed in cages")
    spec = HandSpec(name=hand.name, path=path, description=hand.description.strip(), sources=tuple(hand.sources),
                    cages=tuple(hand.cages), palm=None, fingers=fingers, joints=tuple(joints),
                    couplings=normalised, preshapes={}, mass=float(hand.mass_kg), approach=hand.approach,
                    model=model)
    preshapes = _urdf_preshapes(tree, spec, normalised, sign, scale)
    return replace(spec, preshapes=preshapes)


@dataclass(frozen=True)
class _UrdfTree:
    """A validated ``urdf:`` hand file and the URDF subtree it selects (:func:`_read_urdf_tree`).

    hand : the parsed hand file; urdf_path : the URDF file; fail : ``fail(key, message)``
    raises HandSpecError naming the hand file; links : {link name: <link> element} of the
    whole URDF; chosen : the <joint> elements below ``root_link``, depth first, children in
    file order; by_name : {joint name: element} of ``chosen``; subtree_links : ``root_link``,
    then each chosen joint's child link; moving : names of the chosen joints not fixed."""

    hand: UrdfHandFile
    urdf_path: Path
    fail: Callable[[str, str], None]
    links: dict
    chosen: list
    by_name: dict
    subtree_links: list
    moving: list

    def known(self, key: str, name: str) -> None:
        """Fail at ``key`` unless ``name`` is a joint of the subtree."""
        if name not in self.by_name:
            self.fail(key, f"{name!r} is not a joint below {self.hand.root_link!r} in {self.urdf_path.name}; "
                           f"joints there are {list(self.by_name)}")


def _read_urdf_tree(path: Path, data: dict) -> _UrdfTree:
    """Validate a ``urdf:`` hand file's keys and name, parse its URDF and select the subtree
    below ``root_link`` (depth first, children in file order: PyBullet's order too).

    path : the hand file; data : its mapping -> _UrdfTree. Raises HandSpecError."""
    try:
        hand = UrdfHandFile.model_validate(data)
    except ValidationError as error:
        raise HandSpecError(format_errors(path, error)) from None
    fail = functools.partial(fail_hand_file, path)
    if hand.name != path.stem:
        fail("name", f"must match the file name {path.stem!r}, got {hand.name!r}")
    urdf_path = resolve_urdf(hand.urdf, path, fail)
    try:
        robot = ET.parse(urdf_path).getroot()
    except ET.ParseError as error:
        fail("urdf", f"{urdf_path} is not valid XML: {error}")
    links = {link.get("name"): link for link in robot.findall("link")}
    all_joints = robot.findall("joint")
    if hand.root_link not in links:
        fail("root_link", f"{urdf_path.name} has no link {hand.root_link!r}; links are {sorted(links)}")
    children: dict[str, list] = {}
    for joint in all_joints:
        children.setdefault(joint.find("parent").get("link"), []).append(joint)
    chosen = _subtree_joints(children, hand.root_link)
    by_name = {joint.get("name"): joint for joint in chosen}
    subtree_links = [hand.root_link] + [joint.find("child").get("link") for joint in chosen]
    moving = [name for name, joint in by_name.items() if joint.get("type") != "fixed"]
    for name, joint in by_name.items():
        if joint.get("type") not in ("revolute", "prismatic", "fixed", "continuous"):
            fail("urdf", f"joint {name!r} of {urdf_path.name} is a {joint.get('type')} joint; "
                         f"hands take revolute, prismatic and fixed joints")
    return _UrdfTree(hand=hand, urdf_path=urdf_path, fail=fail, links=links, chosen=chosen, by_name=by_name,
                     subtree_links=subtree_links, moving=moving)


def _subtree_joints(children: dict, root: str) -> list:
    """The <joint> elements below link ``root``, depth first; ``children`` is {parent link:
    [<joint> element]} in file order, which each link's joints keep."""
    chosen = []

    def walk(link):
        for joint in children.get(link, []):
            chosen.append(joint)
            walk(joint.find("child").get("link"))

    walk(root)
    return chosen


def _check_closing(tree: _UrdfTree) -> None:
    """Fail unless every ``closing:`` joint is a revolute or prismatic joint of the subtree
    with a <limit>."""
    by_name = tree.by_name
    for joint_name in tree.hand.closing:
        tree.known(f"closing.{joint_name}", joint_name)
        if by_name[joint_name].get("type") not in ("revolute", "prismatic") or by_name[joint_name].find("limit") is None:
            tree.fail(f"closing.{joint_name}",
                      "a closing joint must be revolute or prismatic with <limit lower upper>")


def _finger_of(tree: _UrdfTree) -> dict[str, str]:
    """{joint name: finger} for the joints ``fingers:`` lists and, below them, their fixed
    (and otherwise unlisted) descendants; joints on no finger are left out (the palm)."""
    by_name, fail = tree.by_name, tree.fail
    finger_of: dict[str, str] = {}
    for finger, names in tree.hand.fingers.items():
        if not names:
            fail(f"fingers.{finger}", "needs at least one joint")
        for name in names:
            tree.known(f"fingers.{finger}", name)
            if name in finger_of:
                fail(f"fingers.{finger}", f"{name!r} is already on finger {finger_of[name]!r}")
            finger_of[name] = finger
    # fixed (and otherwise unlisted) descendants of a finger joint belong to its finger
    parent_joint = {joint.find("child").get("link"): joint.get("name") for joint in tree.chosen}
    for joint in tree.chosen:
        name = joint.get("name")
        if name in finger_of:
            continue
        up = parent_joint.get(joint.find("parent").get("link"))
        while up is not None and up not in finger_of:
            up = parent_joint.get(by_name[up].find("parent").get("link"))
        if up is not None:
            finger_of[name] = finger_of[up]
    return finger_of


def _urdf_couplings(tree: _UrdfTree) -> dict[str, tuple[str, float]]:
    """{follower: (leader, multiplier)} in URDF values, from ``couplings:`` or else the
    URDF's <mimic> tags, checked (moving joints, no closing follower, one leader each, no
    chains)."""
    hand, fail = tree.hand, tree.fail
    if hand.couplings is not None:
        raw = [(c.leader, c.follower, c.multiplier, f"couplings.{i}") for i, c in enumerate(hand.couplings)]
    else:
        raw = []
        for name, joint in tree.by_name.items():
            mimic = joint.find("mimic")
            if mimic is not None:
                if float(mimic.get("offset", 0) or 0) != 0:
                    fail("couplings",
                         f"{tree.urdf_path.name}: {name!r} mimics with an offset; give couplings: instead")
                raw.append((mimic.get("joint"), name, float(mimic.get("multiplier", 1) or 1), f"<mimic> of {name}"))
    couplings = {}
    for leader, follower, multiplier, key in raw:
        for joint_name in (leader, follower):
            tree.known(key, joint_name)
            if joint_name not in tree.moving:
                fail(key, f"{joint_name!r} is a fixed joint")
        if follower in hand.closing:
            fail(key, f"follower {follower!r} must not be in closing: its leader {leader!r} moves it")
        if follower in couplings:
            fail(key, f"{follower!r} is already driven")
        couplings[follower] = (leader, multiplier)
    for follower, (leader, _) in couplings.items():
        if leader in couplings:
            fail("couplings", f"leader {leader!r} is itself a follower")
    return couplings


def _link_names(tree: _UrdfTree) -> dict[str, str]:
    """{URDF link: name in the written URDF} for the subtree (``root_link`` becomes ``palm``);
    fails if a link below the root is called ``palm`` or ``collision:`` names a link not in
    the subtree."""
    hand, subtree_links = tree.hand, tree.subtree_links
    name_of = {hand.root_link: "palm"}
    for link in subtree_links[1:]:
        if link == "palm":
            tree.fail("urdf", f"{tree.urdf_path.name} has a link named 'palm' below the root; rename it")
        name_of[link] = link
    for link_name in hand.collision:
        if link_name not in subtree_links:
            tree.fail(f"collision.{link_name}", f"not a link below {hand.root_link!r}; links are {subtree_links}")
    return name_of


def _scaled(transform: np.ndarray, scale: float) -> np.ndarray:
    """A copy of a (4, 4) transform with its translation multiplied by ``scale`` (m -> F_l)."""
    out = transform.copy()
    out[:3, 3] *= scale
    return out


def _link_shapes(tree: _UrdfTree, finger_of: dict, name_of: dict, to_hand: np.ndarray,
                 scale: float) -> tuple[dict, dict]:
    """Collision shapes and colours of the subtree's links, keyed by written link name.

    finger_of : {joint: finger}; name_of : {URDF link: written name}; to_hand : (4, 4) root
    link frame -> hand frame; scale : F_l per metre -> ({link: tuple of Shape, lengths in
    F_l, in the link frame (the hand frame for the palm)}, {link: rgba tuple})."""
    hand, urdf_path = tree.hand, tree.urdf_path
    shapes, colours = {}, {}
    finger_links = {tree.by_name[j].find("child").get("link") for j in finger_of}
    for link in tree.subtree_links:
        element = tree.links.get(link)
        if element is None:
            tree.fail("urdf", f"{urdf_path.name}: joint child link {link!r} is not defined")
        re_frame = to_hand if link == hand.root_link else np.eye(4)
        mode = hand.collision.get(link, "parts" if link in finger_links else "hull")
        shapes[name_of[link]] = tuple(_collision_shapes(tree, link, element, re_frame, mode, scale))
        material = element.find("visual/material/color")
        colour = (tuple(float(v) for v in material.get("rgba").split()) if material is not None
                  else hand.finger_colour if link in finger_links else hand.colour)
        colours[name_of[link]] = tuple(colour or ((0.85, 0.55, 0.2, 1.0) if link in finger_links
                                                  else (0.35, 0.35, 0.4, 1.0)))
    return shapes, colours


def _collision_shapes(tree: _UrdfTree, link: str, element, re_frame: np.ndarray, mode: str,
                      scale: float) -> list[Shape]:
    """The Shapes of one <link> element's <collision> tags, in file order (empty ones skipped).

    re_frame : (4, 4) applied before each collision origin (the hand frame for the root);
    mode : "hull" | "parts" for meshes; scale : F_l per metre -> list of Shape (F_l)."""
    hand, urdf_path, fail = tree.hand, tree.urdf_path, tree.fail
    found = []
    for index, collision in enumerate(element.findall("collision")):
        geometry = collision.find("geometry")
        key = f"urdf: {urdf_path.name}: link {link!r} collision {index}"
        if geometry is None or len(geometry) == 0:
            continue
        item = geometry[0]
        transform = _scaled(re_frame @ _origin(collision), scale)
        if item.tag == "box":
            size = tuple(float(v) * scale for v in item.get("size").split())
            found.append(Shape("box", transform, size))
        elif item.tag in ("cylinder", "capsule"):
            found.append(Shape("cylinder", transform, (float(item.get("radius")) * scale,
                                                       float(item.get("length")) * scale)))
        elif item.tag == "sphere":
            found.append(Shape("sphere", transform, (float(item.get("radius")) * scale,)))
        elif item.tag == "mesh":
            mesh_path = resolve_mesh(item.get("filename", ""), urdf_path)
            if mesh_path is None:
                fail(key.partition(": ")[2], f"mesh file {item.get('filename')!r} not found "
                                             f"(looked beside {urdf_path})")
            mesh_scale = np.array([float(v) for v in item.get("scale", "1 1 1").split()])
            try:
                parts = convex_parts(mesh_path, mode, hand.decompose.threshold, hand.decompose.resolution)
            except ValueError as error:
                fail(key.partition(": ")[2], str(error))
            found.append(Shape("mesh", transform, (),
                               tuple((v * mesh_scale * scale, f) for v, f in parts)))
        else:
            fail(key.partition(": ")[2], f"unknown geometry <{item.tag}>")
    return found


def _joint_spec(tree: _UrdfTree, joint, finger_of: dict, name_of: dict, colours: dict, sign: dict,
                to_hand: np.ndarray, scale: float) -> JointSpec:
    """The JointSpec of one chosen <joint> element, in the written URDF's frames and F_l.

    finger_of : {joint: finger}; name_of : {URDF link: written name}; colours : {written
    link: rgba}; sign : {joint: +1.0 | -1.0} (-1 flips the axis and limits so that a positive
    step closes); to_hand : (4, 4) root link frame -> hand frame; scale : F_l per metre."""
    hand, fail = tree.hand, tree.fail
    name = joint.get("name")
    parent_link = joint.find("parent").get("link")
    origin = _origin(joint)
    if parent_link == hand.root_link:
        origin = to_hand @ origin
    xyz, rpy = _xyz_rpy(_scaled(origin, scale))
    kind = joint.get("type")
    kind = "revolute" if kind == "continuous" else kind
    axis_element = joint.find("axis")
    axis = np.array([float(v) for v in axis_element.get("xyz").split()]) if axis_element is not None \
        else np.array([1.0, 0.0, 0.0])
    if kind != "fixed" and np.linalg.norm(axis) < 1e-12:
        fail("urdf", f"{tree.urdf_path.name}: joint {name!r} has a zero axis")
    axis = axis / max(np.linalg.norm(axis), 1e-12) * sign[name]
    lower, upper = _joint_limits(tree, joint, kind, sign[name], scale)
    effort = hand.joint_effort.get(name)
    if effort is None and kind != "fixed":
        limit = joint.find("limit")
        effort = float(limit.get("effort", 0) or 0) if limit is not None else 0.0
    if kind != "fixed" and not effort > 0:
        fail(f"joint_effort.{name}", f"needs a motor limit > 0 (the URDF gives {effort!r})")
    return JointSpec(
        name=name, finger=finger_of.get(name), parent=name_of[parent_link], origin_xyz=xyz, origin_rpy=rpy,
        kind=kind, axis=axis, lower=lower, upper=upper, closes=name in hand.closing,
        length=0.0, width=0.0, thickness=0.0,
        colour=colours[name_of[joint.find("child").get("link")]],
        max_torque=float(effort) if kind != "fixed" else 0.0, child=name_of[joint.find("child").get("link")])


def _joint_limits(tree: _UrdfTree, joint, kind: str, sign: float, scale: float) -> tuple[float, float]:
    """(lower, upper) of a <joint> element in the spec's units: rad for a revolute joint
    ([-pi, pi] for a continuous one without limits), F_l for a prismatic one (``scale``: F_l
    per metre), swapped and negated if ``sign`` < 0; (0, 0) for a fixed joint (``kind``,
    continuous already read as revolute)."""
    lower = upper = 0.0
    if kind != "fixed":
        limit = joint.find("limit")
        if limit is None or limit.get("lower") is None or limit.get("upper") is None:
            if joint.get("type") != "continuous":
                tree.fail("urdf", f"{tree.urdf_path.name}: joint {joint.get('name')!r} has no <limit lower upper>")
            lower, upper = -np.pi, np.pi
        else:
            lower, upper = float(limit.get("lower")), float(limit.get("upper"))
        if kind == "prismatic":
            lower, upper = lower * scale, upper * scale
        if sign < 0:
            lower, upper = -upper, -lower
    return lower, upper


def _urdf_preshapes(tree: _UrdfTree, spec: HandSpec, couplings: dict, sign: dict, scale: float) -> dict:
    """{cage: {moving joint: value}} of the ``preshapes:`` (rad, or F_l for a prismatic joint;
    ``open`` / ``closed`` the limits), followers filled in by ``couplings`` ({follower:
    (leader, multiplier)}, normalised); ``sign`` {joint: +-1.0}, ``scale`` F_l per metre."""
    fail = tree.fail
    joint_by_name = {joint.name: joint for joint in spec.joints}
    preshapes = {}
    for cage, values in tree.hand.preshapes.items():
        angles = {}
        for name, value in values.items():
            key = f"preshapes.{cage}.{name}"
            tree.known(key, name)
            joint = joint_by_name[name]
            if joint.kind == "fixed":
                fail(key, "is a fixed joint")
            if name in couplings:
                fail(key, f"is driven by {couplings[name][0]!r}; set the leader")
            if value == "open":
                angle = joint.lower
            elif value == "closed":
                angle = joint.upper
            else:
                angle = sign[name] * (np.radians(value) if joint.kind == "revolute" else value * scale)
            if not joint.lower - 1e-9 <= angle <= joint.upper + 1e-9:
                fail(key, f"{value} is outside the joint's limits")
            angles[name] = float(angle)
        full = apply_couplings(spec, angles)
        for follower in couplings:
            joint = joint_by_name[follower]
            if not joint.lower - 1e-9 <= full[follower] <= joint.upper + 1e-9:
                fail(f"preshapes.{cage}", f"coupled {follower!r} would be outside its limits")
        preshapes[cage] = full
    return preshapes


def _reach(joints: list, shapes: dict, couplings: dict) -> dict:
    """Per moving joint, a bound (F_l per unit value) on how far a point it moves goes per
    unit step: for a revolute joint the farthest point of the links below it from its axis
    origin (offsets along the chain, plus prismatic travel, plus the link's own radius);
    for a prismatic joint 1 (its axis has length F_l); plus |multiplier| x the reach of
    each follower it drives."""
    child_of = {joint.name: joint.child for joint in joints}
    by_parent: dict[str, list] = {}
    for joint in joints:
        by_parent.setdefault(joint.parent, []).append(joint)
    radius = {link: float(np.linalg.norm(np.concatenate([s.points() for s in items]), axis=1).max())
              if items else 0.0 for link, items in shapes.items()}

    def farthest(link: str) -> float:
        """Bound on |point - origin of link| over the link and everything below it."""
        best = radius.get(link, 0.0)
        for joint in by_parent.get(link, []):
            travel = (joint.upper - joint.lower) if joint.kind == "prismatic" else 0.0
            best = max(best, float(np.linalg.norm(joint.origin_xyz)) + travel + farthest(joint.child))
        return best

    own = {}
    for joint in joints:
        if joint.kind == "fixed":
            continue
        own[joint.name] = 1.0 if joint.kind == "prismatic" else farthest(child_of[joint.name])
    total = dict(own)
    for follower, (leader, multiplier) in couplings.items():
        total[leader] = total[leader] + abs(multiplier) * own[follower]
    return total


# ------------------------------------------------------------------ writing


def _geometry_xml(shape: Shape, scale: float, folder: Path) -> list[tuple[str, np.ndarray]]:
    """(geometry xml, (4, 4) origin in metres) per collision element; mesh parts become OBJ files in ``folder``."""
    transform = shape.transform.copy()
    transform[:3, 3] *= scale
    if shape.kind == "box":
        return [(f'<box size="{vec_text(np.asarray(shape.size) * scale)}"/>', transform)]
    if shape.kind == "cylinder":
        return [(f'<cylinder radius="{shape.size[0] * scale:.10g}" length="{shape.size[1] * scale:.10g}"/>',
                 transform)]
    if shape.kind == "sphere":
        return [(f'<sphere radius="{shape.size[0] * scale:.10g}"/>', transform)]
    out = []
    for vertices, faces in shape.parts:
        lines = [f"v {vec_text(v)}" for v in vertices * scale] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
        text = "\n".join(lines) + "\n"
        # content-addressed and kept (not in the loading's temporary folder), so that a viewer
        # can read a link's mesh back from PyBullet's visual shape data after the loading
        path = folder / f"{hashlib.sha256(text.encode()).hexdigest()[:32]}.obj"
        if not path.is_file():
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.parent / f".{path.stem}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp"
            tmp.write_text(text)
            os.replace(tmp, path)
        out.append((f'<mesh filename="{path}"/>', transform))
    return out


def read_obj(path: str | Path) -> tuple[np.ndarray, np.ndarray] | None:
    """(n, 3) vertices and (m, 3) faces of an OBJ file of triangles as :func:`model_urdf`
    writes them; None if the file is gone or holds something else."""
    try:
        vertices, faces = [], []
        for line in Path(path).read_text().splitlines():
            if line.startswith("v "):
                vertices.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                faces.append([int(x.split("/")[0]) - 1 for x in line.split()[1:4]])
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if not vertices or not faces:
        return None
    return np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)


def model_urdf(spec, finger_length: float, total_mass: float) -> str:
    """URDF text of a URDF hand scaled to ``finger_length`` metres; its convex parts are
    OBJ files (named by their content) in ``<hand cache>/meshes/``, written if missing, so
    that they outlive a loading's temporary folder."""
    model: UrdfModel = spec.model
    scale = float(finger_length)
    folder = _cache_folder() / "meshes"
    volumes = np.array([max(model.volumes[link], 1e-9) for link in model.links])
    floor = 0.01 * volumes.mean()
    masses = dict(zip(model.links, total_mass * np.maximum(volumes, floor) / np.maximum(volumes, floor).sum()))
    parts = [f'<?xml version="1.0"?>\n<robot name="{spec.name}">']
    for index, (link, items) in enumerate(model.links.items()):
        points = (np.concatenate([s.points() for s in items]) * scale if items else np.zeros((1, 3)))
        low, high = points.min(axis=0), points.max(axis=0)
        size = np.maximum(high - low, 1e-4 * scale)
        mass = masses[link]
        inertia = np.maximum(box_inertia(mass, size), 1e-12)
        body = [f'  <link name="{link}">',
                f'    <inertial><origin xyz="{vec_text((low + high) / 2)}"/><mass value="{mass:.10g}"/>'
                f'<inertia ixx="{inertia[0]:.10g}" ixy="0" ixz="0" iyy="{inertia[1]:.10g}" iyz="0" '
                f'izz="{inertia[2]:.10g}"/></inertial>']
        for number, shape in enumerate(items):
            for geometry, transform in _geometry_xml(shape, scale, folder):
                xyz, rpy = _xyz_rpy(transform)
                origin = f'<origin xyz="{vec_text(xyz)}" rpy="{vec_text(rpy)}"/>'
                body.append(f'    <visual>{origin}<geometry>{geometry}</geometry>'
                            f'<material name="{link}_{number}">'
                            f'<color rgba="{vec_text(model.colours[link])}"/></material>'
                            f'</visual>')
                body.append(f"    <collision>{origin}<geometry>{geometry}</geometry></collision>")
        body.append("  </link>")
        parts.append("\n".join(body))
    for joint in spec.joints:
        text = [f'  <joint name="{joint.name}" type="{joint.kind}">',
                f'    <parent link="{joint.parent}"/><child link="{joint.child}"/>',
                f'    <origin xyz="{vec_text(joint.origin_xyz * scale)}" rpy="{vec_text(joint.origin_rpy)}"/>']
        if joint.kind != "fixed":
            axis = joint.axis * (scale if joint.kind == "prismatic" else 1.0)
            text.append(f'    <axis xyz="{vec_text(axis)}"/>')
            text.append(f'    <limit lower="{joint.lower:.10g}" upper="{joint.upper:.10g}" effort="1000" velocity="10"/>')
        text.append("  </joint>")
        parts.append("\n".join(text))
    parts.append("</robot>\n")
    return "\n".join(parts)
