"""Hands from URDF files (geocage.hands.urdf): loading, errors, and closing around a bar.

What the spec says is read back from PyBullet (joint kinds, limits, link names), and
closing is measured again in a fresh world built from the returned grasp alone."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
import yaml
from test_hands import FINGER_LENGTH, METRES_PER_UNIT, PENETRATION_TOLERANCE, dumbbell

from geocage.grasp.closing import set_closing
from geocage.grasp.synthesis import link_distances, load_hand_body, set_joint_angles, synthesize_hand_grasp
from geocage.hands.library import load_hand
from geocage.hands.spec import HANDS_DIR, HandSpecError
from geocage.sim import physics

GRIPPERS = ("pr2_gripper", "panda_hand", "xarm_gripper")
# (moving URDF joints, of which closing, followers, kinds)
EXPECTED = {"pr2_gripper": (2, 2, 0, {"revolute"}), "panda_hand": (2, 1, 1, {"prismatic"}),
            "xarm_gripper": (6, 1, 5, {"revolute"})}


@pytest.fixture(autouse=True)
def hand_cache(tmp_path_factory, monkeypatch):
    """Convex parts go to one cache for the whole test session, never into data/derived."""
    monkeypatch.setenv("GEOCAGE_HAND_CACHE", str(tmp_path_factory.getbasetemp() / "hand_parts"))


@pytest.mark.parametrize("name", GRIPPERS)
def test_urdf_hand_loads_with_its_joints_limits_and_couplings(name):
    spec = load_hand(name)
    moving, closing, followers, kinds = EXPECTED[name]
    assert len(spec.revolute_joints) == moving and len(spec.couplings) == followers
    assert sum(joint.closes for joint in spec.joints) == closing
    assert {spec.joint(n).kind for n in spec.revolute_joints} == kinds
    assert spec.fingers == ("left", "right") and spec.palm is None
    with physics.simulation(gravity=0.0) as client:
        body, indices = load_hand_body(client, spec, FINGER_LENGTH, position=np.zeros(3),
                                       orientation=np.array([0.0, 0.0, 0.0, 1.0]), fixed_base=True)
        for joint in spec.joints:  # names, kinds and limits survive the URDF round trip
            info = p.getJointInfo(body, indices[joint.name], physicsClientId=client)
            assert info[12].decode() == joint.link
            kind = {p.JOINT_REVOLUTE: "revolute", p.JOINT_PRISMATIC: "prismatic", p.JOINT_FIXED: "fixed"}[info[2]]
            assert kind == joint.kind
            if joint.kind != "fixed":
                assert (info[8], info[9]) == pytest.approx((joint.lower, joint.upper), abs=1e-9)
        # every closing joint closes towards its upper limit (the URDF's sign folded in):
        # the fingertips come together along the hand's x
        def tips_apart(value):
            angles = {j.name: getattr(j, value) for j in spec.joints if j.closes}
            full = dict(spec.preshapes["S1"])
            full.update(angles)
            set_closing(client, body, spec, indices, full, list(angles))
            boxes = {finger: np.array([p.getAABB(body, indices[j.name], physicsClientId=client)
                                       for j in spec.finger_joints(finger)]) for finger in spec.fingers}
            centres = {finger: box.mean(axis=(0, 1)) for finger, box in boxes.items()}
            reach = min(box[:, 1, 2].max() for box in boxes.values())
            return abs(centres["left"][0] - centres["right"][0]), reach

        opened, reach = tips_apart("lower")
        closed, _ = tips_apart("upper")
        assert closed < 0.5 * opened
        assert reach > 0.3 * FINGER_LENGTH  # each finger reaches out in front of the palm (+z)
    for follower, (leader, multiplier) in spec.couplings.items():
        assert spec.joint(leader).closes and multiplier in (1.0, -1.0)
        # the follower's preshape is the leader's times the multiplier
        assert spec.preshapes["S1"][follower] == pytest.approx(multiplier * spec.preshapes["S1"][leader])


def test_a_coupled_follower_moves_with_its_leader():
    spec = load_hand("xarm_gripper")
    with physics.simulation(gravity=0.0) as client:
        body, indices = load_hand_body(client, spec, FINGER_LENGTH, position=np.zeros(3),
                                       orientation=np.array([0.0, 0.0, 0.0, 1.0]), fixed_base=True)
        angles = dict(spec.preshapes["S1"])
        angles["drive_joint"] = 0.4
        set_closing(client, body, spec, indices, angles, ["drive_joint"])
        for follower in spec.couplings:
            assert p.getJointState(body, indices[follower], physicsClientId=client)[0] == pytest.approx(0.4)
    # the drive joint moves all six links, so its reach bounds all of them
    assert set(spec.moved_joints("drive_joint")) == set(spec.revolute_joints)


@pytest.mark.parametrize("name", GRIPPERS)
def test_each_gripper_closes_around_a_bar(name):
    """S1 on the dumbbells' bar at scale 4: both fingers end touching the bar, nothing inside it."""
    parts = dumbbell()
    metres_per_unit = 4 * METRES_PER_UNIT
    grasp = synthesize_hand_grasp(parts, name, np.array([0.0, 0.0, 0.12 / 1.05]), np.array([0.0, 0.0, 1.0]),
                                  np.array([1.0, 0.0, 0.0]), "S1", metres_per_unit, line_centre=np.zeros(3),
                                  finger_collisions=True)
    assert grasp["approach_reached"]
    assert all(finger["touching"] for finger in grasp["fingers"].values()), grasp["fingers"]
    spec = load_hand(name)
    angles = dict(zip(grasp["joint_names"], grasp["joint_angles"]))
    for joint in spec.joints:
        if joint.closes:  # closed from the open preshape, not beyond the limit
            assert spec.preshapes["S1"][joint.name] < angles[joint.name] <= joint.upper + 1e-12
    with physics.simulation() as client:
        obj = physics.create_convex_body(client, parts, metres_per_unit=metres_per_unit, density=1000.0,
                                         friction=1.0)
        body, indices = load_hand_body(client, spec, FINGER_LENGTH, position=np.array(grasp["base_position"]),
                                       orientation=np.array(grasp["base_orientation"]), fixed_base=True)
        set_joint_angles(client, body, indices, angles)
        distances = link_distances(client, body, obj.body_id, 4 * FINGER_LENGTH)
    assert min(distances.values()) > -PENETRATION_TOLERANCE
    threshold = 0.01 * FINGER_LENGTH
    for finger in spec.fingers:
        assert min(distances.get(indices[j.name], np.inf) for j in spec.finger_joints(finger)) <= threshold + 1e-6


# ------------------------------------------------------------------ bad specs


def _spec(tmp_path, urdf_text=None, changes=(), name="mine"):
    data = yaml.safe_load((HANDS_DIR / "panda_hand.yaml").read_text())
    data["name"] = name
    if urdf_text is not None:
        (tmp_path / "hand.urdf").write_text(urdf_text)
        data["urdf"] = "hand.urdf"
    data.update(changes)
    (tmp_path / f"{name}.yaml").write_text(yaml.safe_dump(data))
    return tmp_path


URDF = """<?xml version="1.0"?>
<robot name="t">
  <link name="base"><collision><geometry><box size="0.05 0.05 0.02"/></geometry></collision></link>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="jaw"/><axis xyz="1 0 0"/>{limit}</joint>
  <link name="jaw"><collision><geometry>{jaw}</geometry></collision></link>
</robot>
"""


@pytest.mark.parametrize("changes, urdf, key, message", [
    ({"closing": {"panda_finger_joint9": -1}}, None, "closing.panda_finger_joint9", "is not a joint below"),
    ({"root_link": "panda_palm"}, None, "root_link", "has no link 'panda_palm'"),
    ({"fingers": {"left": ["panda_finger_joint1"], "right": ["panda_finger_joint1"]}}, None, "fingers.right",
     "is already on finger"),
    ({"preshapes": {"S2": {"panda_finger_joint1": 0.5}, "S1": {}}}, None, "preshapes.S2.panda_finger_joint1",
     "outside the joint's limits"),
    ({"urdf": "pkg:pybullet_data/no_such_hand.urdf"}, None, "urdf", "no such file"),
    ({"root_link": "base", "fingers": {"left": ["slide"]}, "closing": {"slide": 1}, "couplings": [],
      "preshapes": {"S2": {}, "S1": {}}, "joint_effort": {"slide": 5}},
     URDF.format(limit="", jaw='<box size="0.01 0.01 0.05"/>'), "closing.slide", "with <limit lower upper>"),
    ({"root_link": "base", "fingers": {"left": ["slide"]}, "closing": {"slide": 1}, "couplings": [],
      "preshapes": {"S2": {}, "S1": {}}, "joint_effort": {"slide": 5}},
     URDF.format(limit='<limit lower="0" upper="0.04"/>', jaw='<mesh filename="missing_jaw.stl"/>'),
     "link 'jaw' collision 0", "mesh file 'missing_jaw.stl' not found"),
])
def test_a_bad_urdf_hand_spec_names_the_file_and_the_key(tmp_path, changes, urdf, key, message):
    folder = _spec(tmp_path, urdf, changes)
    with pytest.raises(HandSpecError) as error:
        load_hand("mine", folder=folder)
    text = str(error.value)
    assert str(folder / "mine.yaml") in text and key in text and message in text, text


# ------------------------------------------------------------------ a net that cannot be placed


def test_a_net_that_could_not_be_placed_counts_as_a_failed_grasp(tmp_path):
    """synthesize keeps an empty net (no sphere outside the object) instead of failing the run;
    verify then has no hand (the object falls) and certify lets it escape with no lift."""
    import json

    from geocage.mesh.parts import save_parts
    from geocage.reporting import recording
    from geocage.workflow.execute import StageContext
    from geocage.workflow.params import CertifyParams, VerifyParams
    from stages import certify, verify

    (tmp_path / "grasp").mkdir()
    (tmp_path / "parts").mkdir()
    save_parts(tmp_path / "parts" / "parts.npz", dumbbell())
    grasp = {"hand": "net", "cage": "S1", "metres_per_unit": METRES_PER_UNIT, "finger_length": FINGER_LENGTH,
             "spheres": {"centres": [], "radii": []}, "placed": False, "base_position": [0, 0, 0],
             "base_orientation": [0, 0, 0, 1]}
    (tmp_path / "grasp" / "grasp.json").write_text(json.dumps(grasp))
    label = {"object": "dumbbells", "sample": 1, "scale": 1, "hand": "net", "cage": "S1"}
    inputs = {"grasp": tmp_path / "grasp", "parts": tmp_path / "parts"}

    for stage, module, params in (("verify", verify, {**VerifyParams().model_dump(exclude={"replicates"}), "seed": 1}),
                                  ("certify", certify, {**CertifyParams().model_dump(), "seed": 1})):
        out = tmp_path / stage
        out.mkdir()
        rec = recording.open_recording(out / "recording.rrd", stage)
        module.run(StageContext(stage, label, params, {}, inputs, out, rec))
        rec.flush()
    result = json.loads((tmp_path / "verify" / "result.json").read_text())
    assert result["passed"] is False and result["fell"] is True
    certificate = json.loads((tmp_path / "certify" / "certificate.json").read_text())
    assert certificate["outcome"] == "escaped" and certificate["lift"] == 0.0


def test_the_pipeline_checks_its_hands_before_any_work(tmp_path, monkeypatch):
    """A bad hand file named in hands: stops building the task graph, naming file and key; a
    good one puts the digest of its URDF and meshes into its grasps' cache keys."""
    import shutil

    from geocage.hands import library as hands
    from geocage.workflow.graph import build_graph
    from geocage.workflow.params import load_params

    for name in ("panda_hand", "two_finger", "hexapus", "schunk_sdh", "anthropomorphic"):
        shutil.copy(HANDS_DIR / f"{name}.yaml", tmp_path)
    monkeypatch.setattr(hands, "HANDS_DIR", tmp_path)
    root = HANDS_DIR.parent.parent
    params, base = load_params(root / "params.yaml", ["experiment.objects=[cup]", "experiment.samples=1",
                                                      "experiment.scales=[1]", "hands.S1=[panda_hand]",
                                                      "hands.S2=[net]"])
    keys = {t.label["hand"]: t.params.get("hand_sha256") for t in build_graph(params, base)
            if t.stage == "synthesize"}
    assert keys == {"net": None, "panda_hand": hands.hand_digest("panda_hand")} and len(keys["panda_hand"]) == 64
    data = yaml.safe_load((tmp_path / "panda_hand.yaml").read_text())
    data["closing"] = {"panda_finger_joint2": -1}  # a <mimic> follower listed as closing
    (tmp_path / "panda_hand.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(HandSpecError, match="panda_hand.yaml: <mimic> of panda_finger_joint2: follower"):
        build_graph(params, base)


def test_a_urdf_hand_is_drawn_in_the_recordings_where_bullet_has_it(tmp_path):
    """The sampler reads each link's convex parts back; drawn at the link's pose they lie in
    PyBullet's bounding box of that link, and log_hand writes one mesh entity per link."""
    from scipy.spatial.transform import Rotation

    from geocage.reporting import recording, viewer
    from geocage.reporting.recording import recording_entities
    from geocage.sim.hand import HandSampler

    spec = load_hand("xarm_gripper")
    with physics.simulation() as client:
        body, indices = load_hand_body(client, spec, FINGER_LENGTH, position=np.array([0.1, -0.2, 0.3]),
                                       orientation=Rotation.from_rotvec([0.3, -0.5, 0.2]).as_quat(), fixed_base=True)
        angles = dict(spec.preshapes["S1"])
        angles["drive_joint"] = 0.5
        set_closing(client, body, spec, indices, angles, ["drive_joint"])
        p.performCollisionDetection(physicsClientId=client)
        sampler = HandSampler(client, body, every=1)
        sampler.sample(0)
        timeline = sampler.timeline()
        meshes = viewer.link_meshes(timeline["shapes"])
        assert set(meshes) == {"base"} | {joint.link for joint in spec.joints}  # the sampler names the palm "base"
        for link, mesh in meshes.items():
            column = timeline["link_names"].index(link)
            world = (Rotation.from_quat(timeline["link_quaternion"][0, column]).apply(mesh["vertices"])
                     + timeline["link_position"][0, column])
            low, high = (np.asarray(v) for v in p.getAABB(body, column - 1, physicsClientId=client))
            assert (world >= low - 1e-3).all() and (world <= high + 1e-3).all(), link
    rec = recording.open_recording(tmp_path / "hand.rrd", "hand")
    viewer.log_hand(rec, "verify/hand", timeline["shapes"], timeline["link_names"], np.array([0]),
                    timeline["link_position"], timeline["link_quaternion"])
    rec.flush()
    entities = recording_entities(tmp_path / "hand.rrd")
    assert "/verify/hand/hand_links/meshes/left_finger" in entities
