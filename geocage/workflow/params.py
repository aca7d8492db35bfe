"""Typed, validated parameters: ``params.yaml`` loaded into frozen pydantic models.

One model per section; every field carries a one-line description. Unknown keys,
wrong types and out-of-range values stop the run at load time, before any work,
with a message that names the file and the dotted key (``noise.sigma``).

``-P section.key=value`` overrides are parsed as YAML scalars (``-P noise.sigma=0.02``,
``-P experiment.scales=[1,4]``) and validated like the file itself.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Literal, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from geocage.mesh.objects import (MESH_SUFFIXES, NAME_PATTERN, DiscoveryError, PackageNotInstalled, discover,
                                  resolve_path)
from geocage.workflow.yaml_bounds import MAX_BYTES, YamlBoundError, load_bounded

PROJECT_ROOT = Path(__file__).resolve().parents[2]


class ParamsError(ValueError):
    """params.yaml (or an override) is malformed; the message names file and key."""


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class ObjectSpec(_Section):
    path: str = Field(description="mesh file (OBJ, PLY, STL, OFF), relative to the params file, "
                      "or pkg:PACKAGE/relative/path for a file shipped inside an installed package")
    normalize: Literal["bounding_sphere", "none"] = Field(
        "bounding_sphere", description="bounding_sphere: centre of the minimal bounding sphere at 0, radius 1")
    rotate: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), strict=False, description="rotation (degrees about x, then y, then z) applied before normalising")
    up: Literal["+x", "-x", "+y", "-y", "+z", "-z"] = Field(
        "+z", description="the axis of the loaded mesh that points up when the object stands on a table "
        "(read by noise.model: scan only)")


class Experiment(_Section):
    name: str = Field("table1", description="experiment name: recording ids and report titles derive from it")
    objects: Union[list[str], Literal["all"]] = Field(
        description="object names (keys of the objects: section) to run, or all: every object of objects: "
        "and objects_dir")
    scales: Union[list[float], dict[str, list[float]]] = Field(
        description="scales s (ball radius r = pi / s), one list for all objects or object name -> list")
    samples: int = Field(10, ge=1, description="K, the number of noisy meshes per object")
    seed: int = Field(2013, ge=0, description="master seed; every task's seed derives from it and the task")

    @field_validator("objects")
    @classmethod
    def _objects_unique(cls, value):
        if value == "all":
            return value
        if not value:
            raise ValueError("must name at least one object")
        if len(set(value)) != len(value):
            raise ValueError(f"lists an object twice: {value}")
        return value

    @field_validator("scales")
    @classmethod
    def _scales_positive(cls, value):
        lists = value.values() if isinstance(value, dict) else [value]
        for scales in lists:
            if not scales:
                raise ValueError("a scale list is empty")
            if any(s <= 0 for s in scales):
                raise ValueError(f"scales must be > 0, got {scales}")
        return value

    def scales_for(self, name: str) -> list[float]:
        if isinstance(self.scales, dict):
            return list(self.scales[name])
        return list(self.scales)


class LoadParams(_Section):
    merge_tolerance: float = Field(1e-10, ge=0, description="vertices closer than this, relative to the "
                                   "mesh's extent, are merged")
    max_bytes: int = Field(500_000_000, ge=1, description="a mesh file (an object's, or one a URDF names) larger "
                           "than this is refused before it is read")
    max_vertices: int = Field(5_000_000, ge=1, description="a mesh file with more vertices is refused before it "
                              "is read (counted from its header or lines)")
    max_faces: int = Field(10_000_000, ge=1, description="a mesh file with more faces is refused before it is read")


class ScanParams(_Section):
    """The depth-camera scan (geocage/mesh/scan.py); read only when ``noise.model`` is ``scan``."""

    views: int = Field(4, ge=1, le=16, description="depth cameras on a ring around the object")
    object_radius_m: float = Field(0.10, ge=0.02, le=0.25, description="the object's bounding-sphere radius in "
                                   "metres (a tabletop object)")
    distance_m: float = Field(0.7, ge=0.5, le=2.75, description="camera to object centre, metres (the sensor "
                              "model was fitted between 0.5 and 2.75 m)")
    elevation_deg: float = Field(30.0, ge=0.0, le=89.0, description="the cameras' elevation above the horizontal")
    width: int = Field(640, ge=16, le=4096, description="image width, pixels")
    height: int = Field(480, ge=16, le=4096, description="image height, pixels")
    fov_h_deg: float = Field(58.0, gt=1.0, lt=170.0, description="horizontal field of view, degrees")
    fov_v_deg: float = Field(45.0, gt=1.0, lt=170.0, description="vertical field of view, degrees")
    max_incidence_deg: float = Field(80.0, gt=0.0, lt=90.0, description="no return where the ray meets the "
                                     "surface more obliquely than this (angle to the normal)")
    table_margin_m: float = Field(0.002, ge=0.0, le=0.02, description="points less than this above the table "
                                  "are removed with it (plane segmentation)")
    normal_neighbours: int = Field(20, ge=3, le=200, description="k nearest neighbours of a view's points for "
                                   "its normals (open3d)")
    poisson_box_scale: float = Field(1.5, ge=1.1, le=4.0, description="screened Poisson's box, times the "
                                     "points' extent (reconstruct's is 1.1): room for the surface to close "
                                     "where no camera saw")
    table_cut: bool = Field(True, description="remove the surface below the table and close the cut "
                            "(geocage/mesh/scan_surface.py)")

    @model_validator(mode="after")
    def _object_in_view(self):
        import math

        half = math.radians(min(self.fov_h_deg, self.fov_v_deg)) / 2.0
        if self.object_radius_m > self.distance_m * math.sin(half):
            raise ValueError(f"object_radius_m {self.object_radius_m} does not fit in the cameras' view at "
                             f"distance_m {self.distance_m} (at most {self.distance_m * math.sin(half):.3f} m)")
        return self


class NoiseParams(_Section):
    sigma: float = Field(0.01, ge=0, le=0.5, description="uniform noise half-width, fraction of the bounding-sphere radius")
    min_points: int = Field(40000, ge=0, description="if the original has fewer vertices, add uniform "
                            "surface samples up to this many points before adding noise")
    model: Literal["uniform", "scan"] = Field(
        "uniform", description="uniform: the paper's (every vertex moved by uniform noise, true normals kept); "
        "scan: depth cameras around the object on a table (noise.scan; sigma and min_points unused)")
    scan: ScanParams = ScanParams()


class ReconstructParams(_Section):
    normals: Literal["carried", "estimate"] = Field(
        "carried", description="carried: the normals of the original surface each point came from (what "
        "MeshLab keeps when faces are removed); estimate: open3d normals from the noisy points")
    depth: int = Field(8, ge=4, le=12, description="screened Poisson octree depth")
    point_weight: float = Field(4.0, ge=0, description="screened Poisson interpolation weight")
    samples_per_node: float = Field(1.5, gt=0, description="screened Poisson minimum samples per octree node")
    normal_neighbours: int = Field(20, ge=3, description="k nearest neighbours for normal estimation (open3d)")
    orient_neighbours: int = Field(15, ge=3, description="k for consistent tangent-plane orientation (open3d)")


class RemeshParams(_Section):
    target_vertices: int = Field(1000, ge=100, description="vertex count of the isotropic remesh")
    tolerance: float = Field(0.02, gt=0, le=0.05, description="accepted relative deviation from target_vertices")
    iterations: int = Field(20, ge=1, description="remesh_botsch iterations per attempt")
    max_attempts: int = Field(8, ge=1, description="edge-length adjustments to hit the vertex target")
    predecimate_faces: int = Field(20000, ge=0, description="quadric-decimate the input to this many faces "
                                   "first (topology preserving; 0 = never); speeds remeshing up")


class ScoresParams(_Section):
    geodesic: Literal["hops", "edges", "heat"] = Field(
        "hops", description="ball distance: hops x mean edge length (the paper), edge-length Dijkstra, "
        "or the heat method (potpourri3d)")
    winding: Literal["endpoints", "swept"] = Field(
        "endpoints", description="W = 2 pi - angle between the path's end points (the paper), or the "
        "swept polar angle of the path, capped at 2 pi")
    hop_distance: Literal["vertices", "edges"] = Field(
        "vertices", description="hops: a path of k edges counts k + 1 vertices, p included (the paper's words), "
        "or k edges (one ring more)")
    ranking: Literal["holdable", "paper"] = Field(
        "holdable", description="holdable: closed rings must wind round Z or be real handles, ties by slip margin "
        "(S1) and by S at r/2 (S2), no S2 ball bending toward the hand; paper: by score, ties by vertex index")
    min_ring_edges: float = Field(4.0, ge=0, description="holdable: a non-separating ring counts as a full winding "
                                  "only if at least this many mean edge lengths round")
    slip_cone: float = Field(60.0, ge=0, lt=90, description="holdable: the S1 slip margin is the smallest over "
                             "slides along the ring's axis and along directions tilted from it up to this many "
                             "degrees (0: along the axis only, as before)")
    top: int = Field(5, ge=1, description="how many best balls to keep and draw (the paper's Fig. 7 shows 5)")


PAPER_HANDS = {"S2": ["net", "hexapus", "schunk_sdh", "anthropomorphic"],
               "S1": ["net", "two_finger", "schunk_sdh", "anthropomorphic"]}


class DecomposeParams(_Section):
    threshold: float = Field(0.05, gt=0, le=1, description="CoACD concavity threshold, relative to object size")
    max_convex_hull: int = Field(-1, ge=-1, description="cap on the number of parts (-1: no cap)")
    preprocess_mode: Literal["auto", "on", "off"] = Field("auto", description="CoACD manifold pre-processing")
    preprocess_resolution: int = Field(50, ge=10, description="CoACD pre-processing voxel resolution")
    resolution: int = Field(2000, ge=100, description="CoACD sampling resolution")
    mcts_nodes: int = Field(20, ge=1, description="CoACD tree-search nodes")
    mcts_iterations: int = Field(150, ge=1, description="CoACD tree-search iterations")
    mcts_max_depth: int = Field(3, ge=1, description="CoACD tree-search depth")
    pca: bool = Field(False, description="CoACD PCA pre-alignment")
    merge: bool = Field(True, description="merge adjacent parts whose union stays within the threshold")
    decimate_hulls: bool = Field(True, description="simplify each hull to at most max_ch_vertex vertices")
    max_ch_vertex: int = Field(128, ge=8, description="hull vertex cap (collision cost grows with it)")
    max_faces: int = Field(10000, ge=0, description="decimate the original to this many faces first (0: never)")
    seed: int = Field(0, ge=0, description="CoACD's random seed")


class SimulationParams(_Section):
    finger_length: float = Field(0.155, gt=0, description="F_l in metres (the Schunk SDH's finger); the object "
                                 "is scaled to bounding radius s * F_l / pi, so the ball radius r matches F_l")


class HandsParams(_Section):
    S2: list[str] = Field(PAPER_HANDS["S2"], description="hands tried for sphere cages (paper: Table I): 'net' "
                          "or the name of a hand file in data/hands/ (a link list, geocage/hands/spec.py, or a URDF, geocage/hands/urdf.py)")
    S1: list[str] = Field(PAPER_HANDS["S1"], description="hands tried for circle cages (paper: Table I)")
    allow_paths_outside: bool = Field(False, description="read a hand file's urdf: or a URDF's meshes where they "
                                      "lie outside the hand file's or the URDF's folder (refused by default)")

    @field_validator("S2", "S1")
    @classmethod
    def _hand_files(cls, names: list[str]) -> list[str]:
        from geocage.hands.library import available_hands
        from geocage.hands.spec import HANDS_DIR

        for name in names:
            if name != "net" and not (HANDS_DIR / f"{name}.yaml").is_file():
                raise ValueError(f"no hand {name!r}: not 'net' and no file {HANDS_DIR / (name + '.yaml')}; "
                                 f"hands are {['net'] + available_hands()}")
        if len(set(names)) != len(names):
            raise ValueError(f"a hand is listed twice: {names}")
        return names


class HandOptions(_Section):
    placement: Literal["ball", "point"] = Field(
        "ball", description="ball: the approach line through the ball's centre Z (S1: in the ring's plane); "
        "point: through the grasp point p (this project before)")
    approach: Literal["palm", "any_link"] = Field(
        "palm", description="palm: the palm moves to its clearance, blocking fingers open up to their limits "
        "(the paper); any_link: stop when any link is that close (this project before)")
    autoclose: Literal["wrap", "staged"] = Field(
        "wrap", description="wrap: each joint stops on its own link's contact, distal joints yield and then wrap; "
        "staged: proximal stage first, a distal touch stops it (this project before)")
    max_opening_deg: float | None = Field(
        30.0, ge=0, description="the palm approach opens a blocking finger's proximal joint at most this far "
        "beyond its preshape, degrees; null: up to the joint limits (the paper)")
    approach_distance: float = Field(0.5, gt=0, description="extra start gap to the object, object units")
    palm_clearance: float = Field(0.05, gt=0, description="the approach stops when the palm (or, any_link, "
                                  "any link) is this close, object units")
    approach_tolerance: float = Field(0.1, gt=0, le=1, description="approach stops within this fraction of "
                                      "palm_clearance")
    max_approach_iterations: int = Field(400, ge=1, description="cap on approach steps (moves and finger "
                                         "openings) per roll angle")
    close_threshold: float = Field(0.01, gt=0, description="a segment 'touches' within this fraction of F_l")
    joint_step: float = Field(0.05, gt=0, description="largest autoclose joint step, rad")
    max_close_iterations: int = Field(4000, ge=1, description="cap on autoclose steps")
    finger_collisions: bool = Field(True, description="fingers also stop against each other (and collide in "
                                    "verify); off lets opposing fingertips pass through each other")
    inset_margin: bool = Field(True, description="build the object exactly as verify does")


class SynthesizeParams(_Section):
    net_sphere_radius: float = Field(0.5, gt=0, description="net sphere radius, in mean edge lengths")
    net_offset: float = Field(2.0, ge=0, description="start offset of a net sphere along the normal, mean edge lengths")
    net_clearance: float = Field(0.2, ge=0, description="final gap of a net sphere to the object, mean edge lengths")
    net_path_band: float = Field(1.0, gt=0, description="S1 net: ball vertices within this many mean edge "
                                 "lengths of the path P_r(p)")
    hand: HandOptions = Field(HandOptions(), description="placement and autoclose of the articulated hands")
    rankings: Union[list[Literal["paper", "holdable", "random", "random_holdable", "local"]], None] = Field(
        None, description="which rankings' centres are grasped (graph level, in no key of Table I's tasks): null "
        "= the best centre of scores.ranking, as Table I; or a list among paper, holdable, random (a seeded "
        "uniform centre), random_holdable (uniform over the centres holdable accepts), local (the paper's S and W "
        "of the one-ring ball): every task gets the labels ranking and rank (geocage/scores/candidates.py)")
    candidates: int = Field(1, ge=1, le=20, description="per ranking, the best k centres at distinct places "
                            "(balls apart; label rank 1..k); 1: the best centre only, as Table I")

    @field_validator("rankings")
    @classmethod
    def _rankings_unique(cls, value):
        if value is not None and (not value or len(set(value)) != len(value)):
            raise ValueError(f"must name each ranking once and at least one, got {value}")
        return value


class VerifyParams(_Section):
    density: float = Field(1000.0, gt=0, description="object density, kg/m^3")
    friction: float = Field(1.0, ge=0, description="friction coefficient of every body (the paper: 1)")
    gravity: float = Field(9.81, ge=0, description="m/s^2")
    time_step: float = Field(1.0 / 240.0, gt=0, description="simulation step, s")
    motions: int = Field(10, ge=0, description="random rotations of the hand (the paper: 10)")
    steps_per_motion: int = Field(100, ge=1, description="simulation steps per rotation (the paper: 100)")
    angle: float = Field(1.0471975511965976, ge=0, le=math.pi, description="rotation angle of one motion, rad "
                         "(0: the hand held still; at most pi, a larger turn is a smaller one the other way)")
    angular_speed: float = Field(3.141592653589793, gt=0, description="angular speed of a motion, rad/s")
    distance_threshold: float = Field(0.015, gt=0, le=0.5, description="pass: object within this distance of the "
                                      "hand, m")
    floor_depth: float = Field(2.0, gt=0, description="floor this far below the hand's reference point, m")
    settle_steps: int = Field(0, ge=0, description="steps with the hand still before the motions")
    hand_mass_ratio: float = Field(10.0, gt=0, description="net and articulated hand mass as a multiple of the "
                                   "object's")
    finger_motors: Literal["rigid", "spec", "squeeze"] = Field(
        "rigid", description="rigid: every joint holds its closed angle with a torque limit of 10 x (hand + object) "
        "weight x F_l, the closed configuration a cage is defined for (as the paper's hands; 'legacy' before); "
        "spec: each joint's torque limit from its hand file (the SDH's datasheet 2.1 / 1.4 N m); squeeze: rigid's "
        "limits, closing joints driven 0.2 rad past their closed angles (a friction grasp: the motor ablation only)")
    max_force_factor: float = Field(1000.0, gt=0, description="force limit of the constraint that holds the hand's "
                                    "base, / weight of hand + object (every hand)")
    solver_iterations: int = Field(50, ge=1, description="PyBullet solver iterations per step")
    contact_breaking_threshold: float = Field(0.02, gt=0, description="Bullet contact breaking threshold, object units")
    inset_margin: bool = Field(True, description="inset hulls by PyBullet's 1 mm margin so the object keeps its size")
    stop: Literal["decided", "end"] = Field(
        "decided", description="decided: stop simulating at the step the verdict is certain (the object touched the "
        "floor, or is below the hand's reach for good; the same passed as end); end: every step, as the paper")
    pose_every: int = Field(1, ge=1, le=1000, description="recording: the object's and the hand's poses every this "
                            "many simulation steps (and the last), the links and plots every max(10, this); 1 keeps "
                            "every step, 4 or 10 make smaller files (the verdict is the same)")
    replicates: int = Field(1, ge=1, le=100, description="shake every grasp this many times, each with its own "
                            "random rotations (replicate 1 is Table I's verdict; more: results.csv counts the passes, "
                            "replicates.csv and replicates.md the agreement). Not in verify's key: the graph's")

    @model_validator(mode="after")
    def _motion_fits(self):
        """A motion's turn must end within its steps, and the floor lie beyond the pass distance."""
        duration = self.steps_per_motion * self.time_step
        if self.angle / self.angular_speed > duration * (1 + 1e-9):
            raise ValueError(
                f"verify.angle {self.angle:.4g} rad at verify.angular_speed {self.angular_speed:.4g} rad/s takes "
                f"{self.angle / self.angular_speed:.4g} s, longer than verify.steps_per_motion x verify.time_step = "
                f"{duration:.4g} s: raise steps_per_motion to at least "
                f"{math.ceil(self.angle / self.angular_speed / self.time_step - 1e-9)} or lower the angle")
        if self.distance_threshold >= self.floor_depth:
            raise ValueError(f"verify.distance_threshold {self.distance_threshold} m must be below "
                             f"verify.floor_depth {self.floor_depth} m")
        return self


class CertifyParams(_Section):
    max_checks: Union[int, None] = Field(10000, gt=0, description="the planner's budget per grasp, in state checks "
                                      "(deterministic; null: time_limit only)")
    time_limit: float = Field(10.0, gt=0, description="seconds: a safety cap on one grasp's search; a search it stops is "
                              "marked timed_out and depends on the machine's speed")
    planner: Literal["RRTConnect", "RRT", "KPIECE1", "BKPIECE1", "LBKPIECE1", "BITstar", "AORRTC", "PRM"] = Field(
        "RRTConnect", description="OMPL geometric planner (benchmarks/bench_certify.py compares them)")
    penetration: float = Field(0.001, ge=0, description="a state is valid when the object penetrates no hand link "
                               "deeper than this, m (Bullet's contacts in the shake test sink up to 0.7 mm)")
    rollout_steps: int = Field(240, ge=0, description="force rollouts before planning: at most this many steps "
                               "per direction (0: none)")
    rollout_acceleration: float = Field(9.81, gt=0, description="the rollouts' constant acceleration, m/s^2")
    resolution: float = Field(0.5, gt=0, le=1, description="no object point moves more than this fraction of the "
                              "thinnest hand link between checked states")
    energy_checks: int = Field(4000, ge=0, description="state checks, after an escape, for lowering the "
                               "escape-energy bound (bisection on a ceiling)")
    energy_tries: int = Field(4, ge=0, description="bisection tries sharing energy_checks")
    goal_states: int = Field(16, ge=1, description="poses out of the hand's reach given to the planner as goals")
    inset_margin: bool = Field(True, description="build the object as verify does")


class AggregateParams(_Section):
    decimals: int = Field(2, ge=0, le=6, description="decimals of the curvature and winding cells in table1.tex")


class Params(_Section):
    experiment: Experiment
    objects_dir: Union[str, list[str], None] = Field(
        None, description="a folder (its mesh files) or glob, or a list of them, relative to the params file or "
        "pkg:PACKAGE/...: each file becomes an object named by its slugged file stem; an objects: entry of that "
        "name (without path) overrides its settings")
    objects: dict[str, ObjectSpec] = {}
    allow_links_outside: bool = Field(False, description="objects_dir: read mesh files that are symbolic links "
                                      "to files outside their folder (refused by default)")
    load: LoadParams = LoadParams()
    noise: NoiseParams = NoiseParams()
    reconstruct: ReconstructParams = ReconstructParams()
    remesh: RemeshParams = RemeshParams()
    scores: ScoresParams = ScoresParams()
    decompose: DecomposeParams = DecomposeParams()
    simulation: SimulationParams = SimulationParams()
    hands: HandsParams = HandsParams()
    synthesize: SynthesizeParams = SynthesizeParams()
    verify: VerifyParams = VerifyParams()
    certify: CertifyParams = CertifyParams()
    aggregate: AggregateParams = AggregateParams()
    variants: dict[str, list[str]] = Field(
        {}, description="name -> -P overrides (section.key=value): the runs a sweep script makes of this file, "
        "one after another on one store (benchmarks/noise_sweep.py); pipeline.py runs the file without them")

    @field_validator("variants")
    @classmethod
    def _variant_names_are_slugs(cls, value: dict[str, list[str]]) -> dict[str, list[str]]:
        for name, overrides in value.items():
            if not NAME_PATTERN.match(name):
                raise ValueError(f"variant name {name!r} must match {NAME_PATTERN.pattern} (it names a folder)")
            if any("variants" == text.partition("=")[0].split(".")[0].strip() for text in overrides):
                raise ValueError(f"variant {name!r} may not override variants")
        return value

    @field_validator("objects")
    @classmethod
    def _names_are_slugs(cls, value: dict[str, ObjectSpec]) -> dict[str, ObjectSpec]:
        for name in value:
            if not NAME_PATTERN.match(name):
                raise ValueError(f"object name {name!r} must match {NAME_PATTERN.pattern} "
                                 "(it becomes part of file names)")
        return value


def resolve_mesh_path(spec_path: str, base: Path) -> Path:
    """Turn an ``objects.NAME.path`` value into a file path.

    ``pkg:pymeshlab/tests/sample_meshes/bunny.obj`` resolves inside the installed
    package ``pymeshlab``; anything else is relative to ``base`` (the params file's folder).
    """
    try:
        return resolve_path(spec_path, base)
    except PackageNotInstalled as error:
        raise ParamsError(str(error)) from None


def parse_override(text: str) -> tuple[list[str], object]:
    """``"noise.sigma=0.02"`` -> (["noise", "sigma"], 0.02)."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ParamsError(f"override {text!r} must look like section.key=value")
    try:
        value = load_bounded(raw, f"override {text!r}") if raw.strip() else ""
    except YamlBoundError as exc:
        raise ParamsError(str(exc)) from None
    except yaml.YAMLError as exc:
        raise ParamsError(f"override {text!r}: value is not valid YAML ({exc})") from None
    return key.strip().split("."), value


def _apply_override(data: dict, keys: list[str], value: object, text: str) -> None:
    node = data
    for depth, key in enumerate(keys[:-1]):
        child = node.get(key)
        if child is None:
            child = node[key] = {}
        if not isinstance(child, dict):
            raise ParamsError(f"override {text!r}: {'.'.join(keys[:depth + 1])} is not a section")
        node = child
    node[keys[-1]] = value


def _apply_overrides(data: dict, texts, source: str = "") -> dict[str, str]:
    """Apply ``-P`` texts to the raw params ``data``; returns dotted key -> the override's text.
    ``source`` prefixes the text in error messages (a variant's name)."""
    overridden = {}
    for text in texts:
        keys, value = parse_override(text)
        _apply_override(data, keys, value, f"{source}{text}")
        overridden[".".join(keys)] = text
    return overridden


def _format_validation_error(exc: ValidationError, source: str, overridden: dict[str, str] | None = None) -> str:
    """One line per problem; a problem with a key set by ``-P`` names that override
    (``overridden``: dotted key -> the override's text), the others the file."""
    overridden = overridden or {}
    lines = [f"{source}{' with -P overrides' if overridden else ''}: invalid parameters"]
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"])
        got = err.get("input")
        got_text = "" if isinstance(got, dict) else f" (got {got!r})"
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        origin = next((text for key, text in overridden.items() if loc == key or loc.startswith(key + ".")), None)
        where = f"-P {origin}: " if origin is not None else ""
        lines.append(f"  {where}{loc}: {msg}{got_text}")
    return "\n".join(lines)


def load_params(path: Path | str, overrides: list[str] = ()) -> tuple[Params, Path]:
    """Read, override and validate a params file.

    Returns the validated model and the folder relative paths resolve against.
    Raises ParamsError with a message naming the file and key on any problem.
    """
    path = Path(path)
    if not path.is_file():
        raise ParamsError(f"{path}: params file not found")
    if path.stat().st_size > MAX_BYTES:
        raise ParamsError(f"{path}: {path.stat().st_size:,} bytes, more than the bound of {MAX_BYTES:,} bytes "
                          "for a params file")
    try:
        data = load_bounded(path.read_text(), str(path))
    except YamlBoundError as exc:
        raise ParamsError(str(exc)) from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ParamsError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(data, dict):
        raise ParamsError(f"{path}: top level must be a mapping of sections")
    data = copy.deepcopy(data)
    overridden = _apply_overrides(data, overrides)
    base = path.resolve().parent
    _discover_objects(data, base, path)
    try:
        params = Params.model_validate(data)
    except ValidationError as exc:
        raise ParamsError(_format_validation_error(exc, str(path), overridden)) from None
    _check_objects(params, base, path)
    for name, texts in params.variants.items():  # each variant must be a valid run of this file
        varied = copy.deepcopy(data)
        varied_keys = _apply_overrides(varied, texts, f"variants.{name}: ")
        try:
            Params.model_validate(varied)
        except ValidationError as exc:
            raise ParamsError(_format_validation_error(exc, f"{path} variants.{name}", varied_keys)) from None
    return params, base


def _discover_objects(data: dict, base: Path, source: Path) -> None:
    """Add the objects of ``objects_dir`` to ``data["objects"]`` (an entry of the same name
    keeps its settings and takes the discovered path unless it has its own), and expand
    ``experiment.objects: all``: the objects in the order listed, discovered ones after,
    by name. Mutates ``data`` (the raw params, before validation)."""
    objects = data.get("objects")
    if objects is None:
        objects = data["objects"] = {}
    if not isinstance(objects, dict):
        return  # validation reports it
    patterns = data.get("objects_dir")
    if patterns is not None:
        if not (isinstance(patterns, str) or (isinstance(patterns, list) and all(isinstance(p, str) for p in patterns))):
            raise ParamsError(f"{source}: objects_dir must be a folder or glob, or a list of them (got {patterns!r})")
        try:
            found = discover(patterns, base)
        except DiscoveryError as exc:
            raise ParamsError(f"{source}: {exc}") from None
        if data.get("allow_links_outside") is not True:  # discover resolved the links; look at them
            _refuse_links_outside(patterns, base, source)
        for name, file in found.items():
            entry = objects.get(name)
            if entry is None:
                objects[name] = {"path": file}
            elif isinstance(entry, dict) and "path" not in entry:
                objects[name] = {"path": file, **entry}
    for name, entry in objects.items():
        if isinstance(entry, dict) and "path" not in entry:
            hint = (f"objects_dir has no mesh of that name (found: {', '.join(found) or 'none'})"
                    if patterns is not None else "and there is no objects_dir to find it in")
            raise ParamsError(f"{source}: objects.{name} has no path, {hint}")
    experiment = data.get("experiment")
    if isinstance(experiment, dict) and experiment.get("objects") == "all":
        if not objects:
            raise ParamsError(f"{source}: experiment.objects is all, but objects: and objects_dir name no object")
        experiment["objects"] = list(objects)


def _refuse_links_outside(patterns, base: Path, source: Path) -> None:
    """ParamsError if a mesh file that objects_dir names is a symbolic link to a file outside its
    own folder (someone else's folder can point anywhere on the machine)."""
    import glob

    for pattern in [patterns] if isinstance(patterns, str) else list(patterns):
        if pattern.startswith("pkg:"):
            continue
        target = Path(pattern) if Path(pattern).is_absolute() else base / pattern
        files = ([Path(f) for f in glob.glob(str(target))] if glob.has_magic(str(target))
                 else list(target.iterdir()) if target.is_dir() else [target])
        for file in sorted(f for f in files if f.suffix.lower() in MESH_SUFFIXES):
            folder, resolved = file.parent.resolve(), file.resolve()
            if not resolved.is_relative_to(folder):
                raise ParamsError(f"{source}: objects_dir: {file} is a symbolic link to {resolved}, outside its "
                                  f"folder {folder}; set allow_links_outside: true to read it")


def _check_objects(params: Params, base: Path, source: Path) -> None:
    exp = params.experiment
    for name in exp.objects:
        if name not in params.objects:
            raise ParamsError(f"{source}: experiment.objects names {name!r}, which is not in objects: "
                              f"(known: {sorted(params.objects)})")
    if isinstance(exp.scales, dict):
        missing = [n for n in exp.objects if n not in exp.scales]
        if missing:
            raise ParamsError(f"{source}: experiment.scales has no entry for {missing}")
        unknown = [n for n in exp.scales if n not in params.objects]
        if unknown:
            raise ParamsError(f"{source}: experiment.scales names unknown objects {unknown}")
    for name in exp.objects:
        spec = params.objects[name]
        file = resolve_mesh_path(spec.path, base)
        key = f"objects.{name}.path"
        if file.suffix.lower() not in MESH_SUFFIXES:
            raise ParamsError(f"{source}: {key}: {file} is not a mesh file "
                              f"(expected one of {', '.join(MESH_SUFFIXES)})")
        if not file.is_file():
            raise ParamsError(f"{source}: {key}: mesh file {file} not found")
