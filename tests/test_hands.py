"""Articulated hands: hand files, URDFs, placement + autoclose, and the caging test.

Predicates are checked independently of the code under test where possible: joint
counts and link sizes are read back from PyBullet, penetration and touching are
measured again in a fresh PyBullet world built from the returned grasp alone.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile

import numpy as np
import pybullet as p
import pytest
import trimesh
import yaml
from scipy.spatial.transform import Rotation

from geocage.grasp.closed import articulated_hand_builder
from geocage.grasp.synthesis import SQUEEZE_RAD, link_distances, load_hand_body, set_joint_angles, synthesize_hand_grasp
from geocage.hands.library import load_hand
from geocage.hands.model import hand_urdf
from geocage.hands.spec import HAND_NAMES, HANDS_DIR, HandSpecError, apply_couplings, movable_joints
from geocage.mesh.shapes import dumbbell_parts
from geocage.sim import physics
from geocage.sim.shake import verify_grasp

FINGER_LENGTH = 0.155
METRES_PER_UNIT = 1.0 * FINGER_LENGTH / np.pi  # scale 1
CLOSE_THRESHOLD = 0.01  # fraction of F_l, the synthesize default
PENETRATION_TOLERANCE = 1e-4  # m: PyBullet's GJK answers to ~1e-6 m here

REVOLUTE = {"hexapus": 36, "two_finger": 12, "schunk_sdh": 8, "anthropomorphic": 16}
DOF = {"hexapus": 36, "two_finger": 12, "schunk_sdh": 7, "anthropomorphic": 16}


# ------------------------------------------------------------------- objects


def unit_sphere():
    ball = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    return [(ball.vertices, ball.faces)]


def unit_box():
    box = trimesh.creation.box(extents=[2.0 / np.sqrt(3.0)] * 3)  # bounding radius 1
    return [(box.vertices, box.faces)]


def dumbbell():
    """The project's dumbbells as three convex parts, scaled to bounding radius 1."""
    return dumbbell_parts()


# (hand, cage, object, point, normal, axis): the grasp centre on top of the object
CASES = {
    "hexapus-S2-sphere": ("hexapus", "S2", unit_sphere, [0, 0, 1], [0, 0, 1], [1, 0, 0]),
    "hexapus-S2-box": ("hexapus", "S2", unit_box, [0, 0, 1 / np.sqrt(3)], [0, 0, 1], [1, 0, 0]),
    "two_finger-S1-dumbbell": ("two_finger", "S1", dumbbell, [0, 0, 0.12 / 1.05], [0, 0, 1],
                               [1, 0, 0]),
    "schunk_sdh-S2-sphere": ("schunk_sdh", "S2", unit_sphere, [0, 0, 1], [0, 0, 1], [1, 0, 0]),
    "schunk_sdh-S1-dumbbell": ("schunk_sdh", "S1", dumbbell, [0, 0, 0.12 / 1.05], [0, 0, 1],
                               [1, 0, 0]),
    "anthropomorphic-S2-sphere": ("anthropomorphic", "S2", unit_sphere, [0, 0, 1], [0, 0, 1],
                                  [1, 0, 0]),
    "anthropomorphic-S1-dumbbell": ("anthropomorphic", "S1", dumbbell, [0, 0, 0.12 / 1.05],
                                    [0, 0, 1], [1, 0, 0]),
}

_GRASPS: dict = {}


def grasp_for(case: str) -> tuple[dict, list]:
    """Synthesize each case once per session (about 0.1-0.3 s each)."""
    if case not in _GRASPS:
        hand, cage, make, point, normal, axis = CASES[case]
        parts = make()
        grasp = synthesize_hand_grasp(parts, hand, np.array(point, float), np.array(normal, float),
                                      np.array(axis, float), cage, METRES_PER_UNIT,
                                      finger_length=FINGER_LENGTH)
        _GRASPS[case] = (grasp, parts)
    return _GRASPS[case]


def load_urdf(client: int, text: str) -> int:
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "hand.urdf")
        with open(path, "w") as handle:
            handle.write(text)
        return p.loadURDF(path, useFixedBase=True, physicsClientId=client)


def joint_infos(client: int, body: int) -> dict:
    return {info[1].decode(): info for info in
            (p.getJointInfo(body, i, physicsClientId=client)
             for i in range(p.getNumJoints(body, physicsClientId=client)))}


# ---------------------------------------------------------------- hand files


@pytest.mark.parametrize("name", HAND_NAMES)
def test_urdf_loads_with_the_intended_joints(name):
    spec = load_hand(name)
    with physics.simulation() as client:
        body = load_urdf(client, hand_urdf(spec, FINGER_LENGTH))
        infos = joint_infos(client, body)
    revolute = [joint for joint, info in infos.items() if info[2] == p.JOINT_REVOLUTE]
    assert len(revolute) == REVOLUTE[name]
    assert revolute == spec.revolute_joints
    assert len(movable_joints(spec)) == spec.dof == DOF[name]
    for joint in spec.joints:  # limits survive the URDF round trip
        if joint.kind == "revolute":
            assert abs(infos[joint.name][8] - joint.lower) < 1e-9
            assert abs(infos[joint.name][9] - joint.upper) < 1e-9


def test_sdh_coupling_one_command_turns_two_fingers_to_an_equal_spread():
    spec = load_hand("schunk_sdh")
    assert spec.couplings == {"finger2_knuckle": ("finger1_knuckle", 1.0)}
    assert "finger2_knuckle" not in movable_joints(spec)
    urdf = hand_urdf(spec, FINGER_LENGTH)
    assert '<mimic joint="finger1_knuckle"' in urdf

    def closing_azimuths(knuckle_degrees):
        angles = apply_couplings(spec, {"finger1_knuckle": np.radians(knuckle_degrees)})
        with physics.simulation() as client:
            body, indices = load_hand_body(client, spec, FINGER_LENGTH, position=np.zeros(3),
                                           orientation=np.array([0, 0, 0, 1.0]), fixed_base=True)
            set_joint_angles(client, body, indices, angles)
            out = []
            for finger in ("finger1", "finger2", "thumb"):
                state = p.getLinkState(body, indices[f"{finger}_proximal"],
                                       computeForwardKinematics=1, physicsClientId=client)
                closing = Rotation.from_quat(state[5]).apply([0.0, 0.0, 1.0])  # link +z
                assert abs(closing[2]) < 1e-6  # closes parallel to the palm
                out.append(np.degrees(np.arctan2(closing[1], closing[0])) % 360)
        return np.array(out)

    # 0 deg: fingers 1 and 2 parallel, closing straight at the thumb, which closes back
    assert np.abs(closing_azimuths(0.0) - [180, 180, 0]).max() < 1e-4
    # 60 deg: all three close towards the palm centre from 120 deg apart
    assert np.abs(closing_azimuths(60.0) - [240, 120, 0]).max() < 1e-4


def link_frames(spec, finger_length) -> dict:
    """World positions (m) of every joint frame, the hand at the origin, all joints 0."""
    with physics.simulation() as client:
        body, indices = load_hand_body(client, spec, finger_length, position=np.zeros(3),
                                       orientation=np.array([0, 0, 0, 1.0]), fixed_base=True)
        return {name: np.array(p.getLinkState(body, index, computeForwardKinematics=1,
                                              physicsClientId=client)[4])
                for name, index in indices.items()}


def test_sizes_follow_the_finger_length():
    for finger_length in (0.155, 0.31):
        hexapus = link_frames(load_hand("hexapus"), finger_length)
        for k in range(1, 6):  # joint s(k+1) sits one plate (F_l / 6) beyond s(k)
            gap = np.linalg.norm(hexapus[f"f0_s{k + 1}"] - hexapus[f"f0_s{k}"])
            assert abs(gap - finger_length / 6) < 1e-6
        # the palm rim at 0.2 F_l
        assert abs(np.linalg.norm(hexapus["f0_s1"][:2]) - 0.2 * finger_length) < 1e-6
        # SDH: knuckle 16.5 mm, proximal link 86.5 mm, at F_l = 0.155 m (its own size)
        sdh = link_frames(load_hand("schunk_sdh"), finger_length)
        ratio = finger_length / 0.155
        for finger in ("finger1", "finger2", "thumb"):
            knuckle, proximal, distal = (sdh[f"{finger}_{part}"]
                                         for part in ("knuckle", "proximal", "distal"))
            assert abs(np.linalg.norm(proximal - knuckle) - 0.0165 * ratio) < 1e-6
            assert abs(np.linalg.norm(distal - proximal) - 0.0865 * ratio) < 1e-6
            assert abs(np.linalg.norm(knuckle[:2]) - 0.0381 * ratio) < 1e-4


def test_hexapus_fingers_have_equal_angular_spread():
    spec = load_hand("hexapus")
    with physics.simulation() as client:
        body, indices = load_hand_body(client, spec, FINGER_LENGTH, position=np.zeros(3),
                                       orientation=np.array([0, 0, 0, 1.0]), fixed_base=True)
        tips = np.array([p.getLinkState(body, indices[f"f{k}_s6"], computeForwardKinematics=1,
                                        physicsClientId=client)[4] for k in range(6)])
    azimuths = np.degrees(np.arctan2(tips[:, 1], tips[:, 0])) % 360
    assert np.abs(azimuths - 60 * np.arange(6)).max() < 1e-4
    assert np.ptp(np.linalg.norm(tips[:, :2], axis=1)) < 1e-7


def test_two_finger_hand_is_two_opposing_hexapus_fingers():
    hexapus, two = load_hand("hexapus"), load_hand("two_finger")
    assert two.fingers == ("f0", "f3") and two.cages == ("S1",) and hexapus.cages == ("S2",)
    for joint in two.joints:
        twin = hexapus.joint(joint.name)
        assert np.array_equal(joint.origin_xyz, twin.origin_xyz)
        assert (joint.length, joint.lower, joint.upper) == (twin.length, twin.lower, twin.upper)


# ------------------------------------------------------------ bad hand files


def write_hand(folder, name, edit):
    data = yaml.safe_load((HANDS_DIR / "hexapus.yaml").read_text())
    data["name"] = name
    edit(data)
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.parametrize("edit, key, words", [
    (lambda d: d["finger_models"]["tentacle"][2].pop("limits_deg"),
     "finger_models.tentacle.2", "limits_deg"),
    (lambda d: d["finger_models"]["tentacle"][0].update(length=-0.1),
     "finger_models.tentacle.0.length", "greater than 0"),
    (lambda d: d["finger_models"]["tentacle"][0].update(lenght=0.1),
     "finger_models.tentacle.0.lenght", "not permitted"),
    (lambda d: d["fingers"][4].update(model="octopus"), "fingers.4.model", "unknown finger model"),
    (lambda d: d["preshapes"].update(S2={"f0_s9": 10}), "preshapes.S2.f0_s9", "not a revolute joint"),
    (lambda d: d["preshapes"].update(S2={"f0_s1": 120}), "preshapes.S2.f0_s1", "outside"),
    (lambda d: d.update(cages=["S3"]), "cages.0", "S2"),
    (lambda d: d.pop("preshapes"), "preshapes", "required"),
    (lambda d: d["fingers"][0]["mount"].pop("azimuth_deg"), "fingers.0.mount", "azimuth_deg"),
    (lambda d: d.update(cages=["S2", "S1"]), "preshapes", "'S1'"),
])
def test_bad_hand_file_names_the_file_and_the_key(tmp_path, edit, key, words):
    path = write_hand(tmp_path, "broken", edit)
    with pytest.raises(HandSpecError) as error:
        load_hand("broken", folder=tmp_path)
    message = str(error.value)
    assert str(path) in message and f": {key}:" in message and words in message, message


def test_bad_hand_files_other_failures(tmp_path):
    with pytest.raises(HandSpecError, match="no such hand file"):
        load_hand("nonexistent", folder=tmp_path)
    (tmp_path / "garbled.yaml").write_text("name: [unclosed\n")
    with pytest.raises(HandSpecError, match="garbled.yaml: not valid YAML"):
        load_hand("garbled", folder=tmp_path)
    write_hand(tmp_path, "misnamed", lambda d: d.update(name="other"))
    with pytest.raises(HandSpecError, match="misnamed.yaml: name: must match"):
        load_hand("misnamed", folder=tmp_path)
    shutil.copy(HANDS_DIR / "hexapus.yaml", tmp_path / "hexapus.yaml")
    (tmp_path / "pair.yaml").write_text(
        "name: pair\nextends: hexapus\nkeep_fingers: [f0, f9]\ncages: [S1]\npreshapes: {S1: {}}\n")
    with pytest.raises(HandSpecError, match=r"pair.yaml: keep_fingers: hexapus has no finger\(s\) \['f9'\]"):
        load_hand("pair", folder=tmp_path)


# ----------------------------------------------------------- autoclose


@pytest.mark.parametrize("case", list(CASES))
def test_autoclose_touches_or_reaches_limits_without_penetrating(case):
    grasp, parts = grasp_for(case)
    hand, cage = CASES[case][:2]
    json.dumps(grasp)  # the artefact is plain JSON
    assert grasp["hand"] == hand and grasp["cage"] == cage and grasp["dof"] == DOF[hand]
    assert len(grasp["joint_names"]) == len(grasp["joint_angles"]) == REVOLUTE[hand]
    assert grasp["all_fingers_closed"]
    # the palm reaches its clearance; the SDH's fingers, opened flat, still stand on the
    # scale-1 objects and stop its palm a fraction of a millimetre short
    clearance = grasp["parameters"]["palm_clearance"] * METRES_PER_UNIT
    assert grasp["approach_reached"] or (hand == "schunk_sdh" and grasp["palm_distance"] < 1.5 * clearance)

    # measured again, in a fresh world built from the grasp alone
    spec = load_hand(hand)
    threshold = CLOSE_THRESHOLD * FINGER_LENGTH
    angles = dict(zip(grasp["joint_names"], grasp["joint_angles"]))
    with physics.simulation() as client:
        obj = physics.create_convex_body(client, parts, metres_per_unit=METRES_PER_UNIT,
                                         density=1000.0, friction=1.0)
        body, indices = load_hand_body(client, spec, FINGER_LENGTH,
                                       position=np.array(grasp["base_position"]),
                                       orientation=np.array(grasp["base_orientation"]),
                                       fixed_base=True)
        set_joint_angles(client, body, indices, angles)
        distances = link_distances(client, body, obj.body_id, 4 * FINGER_LENGTH)
        palm_normal = Rotation.from_quat(grasp["base_orientation"]).apply([0, 0, 1.0])
    assert min(distances.values()) > -PENETRATION_TOLERANCE  # nothing inside the object
    # the same measure in another world: Bullet's GJK moves by up to ~5e-5 m where a box face
    # lies parallel to a hull face (seen for the anthropomorphic hand on the bar)
    assert abs(min(distances.values()) - grasp["min_distance"]) < PENETRATION_TOLERANCE
    assert np.abs(palm_normal - [0, 0, -1]).max() < 1e-12  # palm faces the object
    for finger in spec.fingers:
        nearest = min(distances.get(indices[j.name], np.inf) for j in spec.finger_joints(finger))
        at_limit = all(angles[j.name] >= j.upper - 1e-9 for j in spec.closing_joints(finger))
        assert nearest <= threshold + 1e-9 or at_limit, (finger, nearest)
    for name, angle in angles.items():  # within limits, non-closing joints at the preshape
        joint = spec.joint(name)
        assert joint.lower - 1e-12 <= angle <= joint.upper + 1e-12
        if not joint.closes:
            assert angle == grasp["preshape"][name]


def test_two_finger_closes_symmetrically_across_the_bar():
    grasp, _ = grasp_for("two_finger-S1-dumbbell")
    angles = dict(zip(grasp["joint_names"], grasp["joint_angles"]))
    # the dumbbell is mirror-symmetric across the bar: the two fingers close alike
    assert max(abs(angles[f"f0_s{k}"] - angles[f"f3_s{k}"]) for k in range(1, 7)) < 1e-6
    # stretched fingers across the bar's axis (x): hand x is orthogonal to it
    hand_x = Rotation.from_quat(grasp["base_orientation"]).apply([1.0, 0, 0])
    assert abs(hand_x[0]) < 1e-12


def test_finger_collisions_keep_fingers_apart():
    hand, cage, make, point, normal, axis = CASES["two_finger-S1-dumbbell"]
    parts = make()
    spec = load_hand(hand)
    gaps, grasps = {}, {}
    for finger_collisions in (False, True):
        grasp = synthesize_hand_grasp(parts, hand, point, normal, axis, cage, METRES_PER_UNIT,
                                      finger_collisions=finger_collisions)
        assert grasp["all_fingers_closed"] and grasp["min_distance"] > 0
        grasps[finger_collisions] = grasp
        angles = dict(zip(grasp["joint_names"], grasp["joint_angles"]))
        with physics.simulation() as client:
            body, indices = load_hand_body(client, spec, FINGER_LENGTH,
                                           position=np.array(grasp["base_position"]),
                                           orientation=np.array(grasp["base_orientation"]),
                                           fixed_base=True)
            set_joint_angles(client, body, indices, angles)
            f0 = [indices[f"f0_s{k}"] for k in range(1, 7)]
            f3 = [indices[f"f3_s{k}"] for k in range(1, 7)]
            gaps[finger_collisions] = min(
                point[8] for a in f0 for b in f3
                for point in p.getClosestPoints(body, body, 0.05, linkIndexA=a, linkIndexB=b,
                                                physicsClientId=client))
        if finger_collisions:
            assert all(s["touching"] or s["at_limit"] or s["against_finger"]
                       for s in grasp["fingers"].values())
            # the caging test runs with collisions between the fingers
            result = verify_grasp(parts, articulated_hand_builder(grasp), METRES_PER_UNIT, 0,
                                  motions=1)
            assert result["initial_distance"] > 0
    # around the thin bar the fingers cross unless they are kept apart
    assert gaps[False] < -0.005
    assert gaps[True] > -PENETRATION_TOLERANCE
    # the builder makes the crossed fingers collide only if the grasp asks for it
    for finger_collisions in (False, True):
        crossed = dict(grasps[False], parameters=dict(grasps[False]["parameters"],
                                                      finger_collisions=finger_collisions))
        with physics.simulation() as client:
            built = articulated_hand_builder(crossed)(
                client, physics.HandContext(METRES_PER_UNIT, 0.1, 1.0))
            physics.step(client)
            contacts = p.getContactPoints(built.body_id, built.body_id, physicsClientId=client)
        assert bool(contacts) == finger_collisions


def test_hexapus_closes_all_fingers_around_a_sphere_and_the_cage_holds():
    grasp, parts = grasp_for("hexapus-S2-sphere")
    spec = load_hand("hexapus")
    assert all(status["touching"] for status in grasp["fingers"].values())
    # the fingers wrap past the equator: every fingertip ends below the sphere's centre
    angles = dict(zip(grasp["joint_names"], grasp["joint_angles"]))
    with physics.simulation() as client:
        body, indices = load_hand_body(client, spec, FINGER_LENGTH,
                                       position=np.array(grasp["base_position"]),
                                       orientation=np.array(grasp["base_orientation"]),
                                       fixed_base=True)
        set_joint_angles(client, body, indices, angles)
        tips = np.array([p.getLinkState(body, indices[f"f{k}_s6"], computeForwardKinematics=1,
                                        physicsClientId=client)[4] for k in range(6)])
    assert np.all(tips[:, 2] < 0.0)
    for seed in (0, 1):
        result = verify_grasp(parts, articulated_hand_builder(grasp), METRES_PER_UNIT, seed)
        assert result["passed"] and not result["fell"], result
        assert result["initial_distance"] > 0.0


def test_synthesize_and_builder_check_their_inputs():
    parts = unit_sphere()
    with pytest.raises(ValueError, match="used for cages"):
        synthesize_hand_grasp(parts, "hexapus", [0, 0, 1], [0, 0, 1], None, "S1", METRES_PER_UNIT)
    with pytest.raises(ValueError, match="major axis"):
        synthesize_hand_grasp(parts, "two_finger", [0, 0, 1], [0, 0, 1], None, "S1",
                              METRES_PER_UNIT)
    with pytest.raises(ValueError, match="normal must be"):
        synthesize_hand_grasp(parts, "hexapus", [0, 0, 1], [0, 1], None, "S2", METRES_PER_UNIT)
    grasp, _ = grasp_for("hexapus-S2-sphere")
    with pytest.raises(ValueError, match="finger_length"):
        articulated_hand_builder(grasp, finger_length=0.2)
    builder = articulated_hand_builder(grasp)
    with pytest.raises(ValueError, match="m per unit"):
        verify_grasp(parts, builder, 2 * METRES_PER_UNIT, 0)


# ----------------------------------------------------------- controls of the caging test


def test_palm_approach_opens_fingers_at_most_max_opening_beyond_the_preshape():
    hand, cage, make, point, normal, axis = CASES["schunk_sdh-S2-sphere"]
    parts = make()

    def opened(max_opening_deg):
        grasp = synthesize_hand_grasp(parts, hand, np.array(point, float), np.array(normal, float),
                                      np.array(axis, float), cage, METRES_PER_UNIT,
                                      finger_length=FINGER_LENGTH, max_opening_deg=max_opening_deg)
        assert grasp["parameters"]["max_opening_deg"] == max_opening_deg
        return grasp, np.degrees(list(grasp["opened"].values()))

    free, wide = opened(None)  # the paper: up to the joint limits; the fingers open 57-60 deg here
    assert len(wide) == 3 and wide.min() > 50
    capped, narrow = opened(10.0)
    assert len(narrow) == 3 and np.all(narrow <= 10.0 + 1e-9) and narrow.max() > 9.9
    assert capped["palm_distance"] > free["palm_distance"]  # the capped fingers stop the palm earlier
    with pytest.raises(ValueError, match="max_opening_deg"):
        opened(-1.0)


def test_a_hand_left_open_fails():
    grasp, parts = grasp_for("hexapus-S2-sphere")
    opened = dict(grasp, joint_angles=[grasp["preshape"][name] for name in grasp["joint_names"]])
    for seed in (0, 1):
        result = verify_grasp(parts, articulated_hand_builder(opened), METRES_PER_UNIT, seed)
        assert not result["passed"] and result["decided_by"] in ("floor", "reach"), result
    # run to the end, the object lands on the floor
    result = verify_grasp(parts, articulated_hand_builder(opened), METRES_PER_UNIT, 0, stop="end")
    assert not result["passed"] and result["fell"], result


def test_a_hand_closed_round_a_bar_holds_it_without_friction():
    """Two fingers wrapped round the dumbbells' bar at scale 4: the end balls cannot pass
    the ring, so it holds with friction 0 (a cage, not a friction grasp)."""
    hand, cage, make, point, normal, axis = CASES["two_finger-S1-dumbbell"]
    parts = make()
    metres_per_unit = 4 * METRES_PER_UNIT
    grasp = synthesize_hand_grasp(parts, hand, np.array(point, float), np.array(normal, float),
                                  np.array(axis, float), cage, metres_per_unit,
                                  line_centre=np.zeros(3), finger_collisions=True)
    assert grasp["all_fingers_closed"] and grasp["approach_reached"]
    for seed in (0, 1, 2):
        result = verify_grasp(parts, articulated_hand_builder(grasp), metres_per_unit, seed, friction=0.0)
        assert result["passed"], (seed, result)


def test_a_hand_on_the_wrong_side_fails():
    """The same closed hexapus, turned so that its palm faces away from the sphere."""
    grasp, parts = grasp_for("hexapus-S2-sphere")
    turned = Rotation.from_quat(grasp["base_orientation"]) * Rotation.from_rotvec([np.pi, 0.0, 0.0])
    lifted = np.asarray(grasp["base_position"]) + np.array([0.0, 0.0, 0.05])
    wrong = dict(grasp, base_orientation=turned.as_quat().tolist(), base_position=lifted.tolist())
    for seed in (0, 1):
        result = verify_grasp(parts, articulated_hand_builder(wrong), METRES_PER_UNIT, seed)
        assert not result["passed"] and result["decided_by"] in ("floor", "reach"), result
    result = verify_grasp(parts, articulated_hand_builder(wrong), METRES_PER_UNIT, 0, stop="end")
    assert not result["passed"] and result["fell"], result


def test_the_sdh_wraps_an_end_ball_that_its_datasheet_motors_cannot_carry():
    """The SDH on the dumbbells' end ball at scale 4 (about 2.4 kg), palm approach: it wraps
    past the ball's equator; joints that hold their closed angles (``rigid``, Table I) keep
    the object, the SDH datasheet's 2.1 / 1.4 N m (``spec``) give way under its weight."""
    parts = dumbbell()
    metres_per_unit = 4 * METRES_PER_UNIT
    grasp = synthesize_hand_grasp(parts, "schunk_sdh", np.array([1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]),
                                  np.array([0.0, 0.0, 1.0]), "S2", metres_per_unit,
                                  line_centre=np.array([0.7 / 1.05, 0.0, 0.0]), finger_collisions=True)
    assert grasp["approach_reached"] and grasp["all_fingers_closed"]
    angles = dict(zip(grasp["joint_names"], grasp["joint_angles"]))
    assert all(angles[f"{finger}_distal"] > np.radians(45) for finger in ("finger1", "finger2", "thumb"))
    for seed in (0, 1):
        held = verify_grasp(parts, articulated_hand_builder(grasp, motors="rigid"), metres_per_unit, seed)
        dropped = verify_grasp(parts, articulated_hand_builder(grasp, motors="spec"), metres_per_unit, seed)
        assert held["passed"] and not dropped["passed"], (seed, held, dropped)


def test_squeeze_motors_drive_the_closing_joints_past_their_closed_angles():
    """``motors="squeeze"`` (the motor ablation's friction grasp) targets every closing joint
    SQUEEZE_RAD past its closed angle (within its limit); ``rigid`` holds the closed angles.
    With nothing in the way and no gravity, the joints go where their motors drive them."""
    grasp, _ = grasp_for("two_finger-S1-dumbbell")
    spec = load_hand(grasp["hand"])
    closed = dict(zip(grasp["joint_names"], grasp["joint_angles"]))
    for motors, offset in (("rigid", 0.0), ("squeeze", SQUEEZE_RAD)):
        with physics.simulation(gravity=0.0) as client:
            hand = articulated_hand_builder(grasp, motors=motors)(
                client, physics.HandContext(METRES_PER_UNIT, 0.05, 1.0)).body_id
            for _ in range(480):
                p.stepSimulation(physicsClientId=client)
            infos = joint_infos(client, hand)
            for name, angle in closed.items():
                joint = spec.joint(name)
                if not joint.closes:
                    continue
                now = p.getJointState(hand, infos[name][0], physicsClientId=client)[0]
                expected = min(angle + offset, joint.upper)
                assert abs(now - expected) < 0.02, (motors, name, now, angle, expected)
