"""What a researcher sees in the recordings: every hand drawn where the simulation has it,
its motion and plots on the simulation timeline, each mesh once, a layout to open on."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
from conftest import run_pipeline, write_params
from scipy.spatial.transform import Rotation

from geocage.grasp.synthesis import load_hand_body
from geocage.hands.library import load_hand
from geocage.hands.spec import movable_joints
from geocage.reporting.recording import recording_entities
from geocage.sim import physics
from geocage.sim.hand import HandSampler

HANDS = ["hexapus", "two_finger", "schunk_sdh", "anthropomorphic"]


@pytest.mark.parametrize("name", HANDS)
def test_sampled_link_shapes_sit_where_bullet_has_the_links(name):
    """A box drawn at (link frame pose) x (its local visual frame) has its centre at the
    centre of PyBullet's bounding box of that link, in random joint configurations."""
    spec = load_hand(name)
    rng = np.random.default_rng(3)
    with physics.simulation() as client:
        body, indices = load_hand_body(client, spec, 0.155, position=np.array([0.1, -0.2, 0.3]),
                                       orientation=Rotation.from_rotvec([0.3, -0.5, 0.2]).as_quat(),
                                       fixed_base=True)
        sampler = HandSampler(client, body, every=1)
        for _ in range(3):
            for joint in movable_joints(spec):
                low, high = p.getJointInfo(body, indices[joint], physicsClientId=client)[8:10]
                p.resetJointState(body, indices[joint], rng.uniform(low, high), physicsClientId=client)
            p.performCollisionDetection(physicsClientId=client)
            sampler.sample(0)
            timeline = sampler.timeline()
            poses = dict(zip(timeline["link_names"], zip(timeline["link_position"][-1],
                                                         timeline["link_quaternion"][-1])))
            checked = 0
            for shape in timeline["shapes"]:
                if shape["type"] != "box":
                    continue
                position, quaternion = poses[shape["link"]]
                centre = position + Rotation.from_quat(quaternion).apply(shape["position"])
                link = timeline["link_names"].index(shape["link"]) - 1
                low, high = (np.asarray(v) for v in p.getAABB(body, link, physicsClientId=client))
                assert np.allclose(centre, 0.5 * (low + high), atol=2e-3), (shape["link"], centre, low, high)
                checked += 1
            assert checked >= 2
            assert len(timeline["joint_angles"][-1]) == len(timeline["joint_names"]) > 0


@pytest.fixture(scope="module")
def cup_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("viewer")
    params = write_params(tmp, ["cup"], extra={"hands": {"S2": ["net", "hexapus", "schunk_sdh", "anthropomorphic"],
                                                         "S1": ["two_finger"]}, "verify": {"motions": 2},
                                               "decompose": {"max_faces": 2000, "mcts_iterations": 40,
                                                             "resolution": 1000}})
    store, reports = tmp / "derived", tmp / "reports"
    assert run_pipeline(params, store, reports=reports) == 0
    return {"store": store, "reports": reports, "cup": reports / "recordings" / "cup.rrd", "params": params}


def test_every_hand_is_drawn_moving_with_its_plots(cup_run):
    from rerun.chunk import RrdReader

    entities = recording_entities(cup_run["cup"])
    for hand, cage in (("hexapus", "S2"), ("schunk_sdh", "S2"), ("anthropomorphic", "S2"), ("two_finger", "S1")):
        base = f"/verify/k01/s1/{hand}/{cage}"
        assert f"{base}/hand_links/boxes" in entities, hand
        for plot in ("distance", "contact", "joints"):
            assert f"{base}/plots/{plot}" in entities, (hand, plot)
        assert f"/synthesize/k01/s1/{hand}/{cage}/hand/hand_links/boxes" in entities
        assert f"/synthesize/k01/s1/{hand}/{cage}/phase" in entities
    assert "/verify/k01/s1/schunk_sdh/S2/hand_links/cylinders" in entities  # its round palm
    assert "/verify/k01/s1/net/S2/plots/distance" in entities and "/verify/k01/s1/net/S2/hand/net" in entities
    # every box moves: one row per sampled state on sim_step (the start, every 10th state, the last),
    # all of a hand's boxes in each row; synthesize's states on synth_step
    rows, instances = {}, {}
    for chunk in RrdReader(cup_run["cup"]).stream():
        path = str(chunk.entity_path)
        if path.endswith("/hand_links/boxes") and not chunk.is_static:
            rows[path] = rows.get(path, 0) + chunk.num_rows
    sdh = "/verify/k01/s1/schunk_sdh/S2/hand_links/boxes"
    assert rows[sdh] >= 3, rows
    assert rows["/synthesize/k01/s1/schunk_sdh/S2/hand/hand_links/boxes"] >= 3  # approach ... closed


def test_boxes_drawn_in_the_world_match_the_links_aabbs():
    """shapes_in_world (what the recordings draw) against PyBullet's own AABBs."""
    from geocage.reporting import viewer

    spec = load_hand("schunk_sdh")
    with physics.simulation() as client:
        body, indices = load_hand_body(client, spec, 0.155, position=np.array([0.0, 0.1, 0.2]),
                                       orientation=Rotation.from_rotvec([0.2, 0.1, -0.4]).as_quat(), fixed_base=True)
        sampler = HandSampler(client, body, every=1)
        sampler.sample(0)
        timeline = sampler.timeline()
        world = viewer.shapes_in_world(timeline["shapes"], timeline["link_names"], timeline["link_position"],
                                       timeline["link_quaternion"])
        boxes = [s for s in timeline["shapes"] if s["type"] == "box"]
        for shape, centre in zip(boxes, world["box"]["centers"][0]):
            link = timeline["link_names"].index(shape["link"]) - 1
            low, high = (np.asarray(v) for v in p.getAABB(body, link, physicsClientId=client))
            assert np.allclose(centre, 0.5 * (low + high), atol=2e-3)


def test_each_mesh_is_logged_once_and_the_layout_is_there(cup_run):
    from rerun.chunk import RrdReader

    entities = recording_entities(cup_run["cup"])
    originals = [e for e in entities if e.endswith("/original")]
    assert originals == ["/load/original"]
    assert not any(e.startswith("/synthesize/") and e.endswith("/object") for e in entities)
    assert "/noise/k01/original" not in entities and "/reconstruct/k01/points" not in entities
    assert "/scores/k01/s1/legend" in entities
    [blueprint] = RrdReader(cup_run["cup"]).blueprints()
    assert blueprint.application_id == "geocage"


# ----------------------------------------------------------------------------- the real viewer

HAND_COLOURS = [(0.9, 0.75, 0.62), (0.8, 0.7, 0.6)]   # data/hands/anthropomorphic.yaml: fingers, palm
OBJECT_COLOUR = (180, 180, 200)                       # recording.log_mesh's default


def _chroma_pixels(image: np.ndarray, colour, tolerance: float = 0.012) -> int:
    """Pixels of ``image`` (h, w, 3) uint8 lit from ``colour`` (rgb): the same chromaticity
    (shading scales a colour, it does not change its r:g:b) and not dark."""
    rgb = image[..., :3].astype(np.float64)
    total = rgb.sum(axis=2)
    colour = np.asarray(colour, dtype=np.float64)
    near = np.abs(rgb / np.maximum(total, 1)[..., None] - colour / colour.sum()).max(axis=2) < tolerance
    return int((near & (total > 150)).sum())


def _task_entities(params) -> list[str]:
    from geocage.reporting.centres import task_entity
    from geocage.workflow.graph import build_graph
    from geocage.workflow.params import load_params

    loaded, base = load_params(params)
    return [task_entity(t.stage, t.label) for t in build_graph(loaded, base) if t.label.get("object") == "cup"]


def _placement_picture(rrd, params, store, png):
    from PIL import Image

    from geocage.reporting import blueprint, recording
    from geocage.workflow.view import grasp_record

    grasp = "verify/k01/s1/anthropomorphic/S2"
    layout = blueprint.object_blueprint(_task_entities(params), grasp=grasp, tab="placement", play="end", panels=False,
                                        grasp_record=grasp_record(params, store, grasp, "cup"))
    image = np.asarray(Image.open(blueprint.screenshot(rrd, png, layout, recording.APPLICATION_ID, size=(800, 600))))
    height = image.shape[0]
    return image[int(0.1 * height):int(0.97 * height)]  # the placement view: below the tab bar, above the time bar


def test_the_real_viewer_shows_the_placed_hand_on_the_object(cup_run, tmp_path):
    """Rerun's own viewer under Xvfb: the placement tab of a merged recording shows the object
    and the hand in their colours, and without the hand's entities no hand."""
    import subprocess

    from geocage.reporting.recording import rerun_cli

    view = _placement_picture(cup_run["cup"], cup_run["params"], cup_run["store"], tmp_path / "placement.png")
    assert view.std() > 10  # not blank
    hand = sum(_chroma_pixels(view, [255 * c for c in colour], 0.02) for colour in HAND_COLOURS)
    cup = _chroma_pixels(view, OBJECT_COLOUR)
    print(f"hand pixels {hand}, cup pixels {cup}")
    assert hand > 300 and cup > 3000, (hand, cup)
    prefix = "/synthesize/k01/s1/anthropomorphic/S2/hand/"
    dropped = [e for e in recording_entities(cup_run["cup"]) if e.startswith(prefix)]
    assert dropped
    filtered = tmp_path / "no_hand.rrd"
    subprocess.run([rerun_cli(), "rrd", "filter", "-o", str(filtered), str(cup_run["cup"]),
                    *[arg for e in dropped for arg in ("--drop-entity", e)]], check=True, capture_output=True)
    view = _placement_picture(filtered, cup_run["params"], cup_run["store"], tmp_path / "no_hand.png")
    no_hand = sum(_chroma_pixels(view, [255 * c for c in colour], 0.02) for colour in HAND_COLOURS)
    assert no_hand < 0.05 * hand and _chroma_pixels(view, OBJECT_COLOUR) > 3000, (no_hand, hand)


def test_view_prints_the_command_and_names_what_exists(cup_run, capsys, monkeypatch):
    import pipeline

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    common = ["--params", str(cup_run["params"]), "--store", str(cup_run["store"]), "--reports", str(cup_run["reports"])]
    assert pipeline.main(["view", "cup", *common, "--where", "hand=two_finger"]) == 0
    out = capsys.readouterr().out
    assert "grasp: verify[cup, 1, 1, two_finger, S1]" in out
    command = out.strip().splitlines()[-1].split()
    assert command[0].endswith("rerun") and command[1] == str(cup_run["cup"]) and command[2].endswith("cup.rbl")
    assert pipeline.main(["view", "bowl", *common]) == 2
    assert "object 'bowl' is not in this experiment (objects: cup)" in capsys.readouterr().err
    assert pipeline.main(["view", "cup", *common, "--where", "hand=tree"]) == 2
    assert "no task has hand tree (there are: anthropomorphic, hexapus, net, schunk_sdh, two_finger)" in \
        capsys.readouterr().err
    assert pipeline.main(["view", "cup", *common, "--where", "hnd=net"]) == 2
    assert "unknown label 'hnd'" in capsys.readouterr().err


def test_pose_every_keeps_every_kth_pose_and_the_verdict(cup_run, tmp_path):
    """verify.pose_every: the object's poses on sim_step every k-th step and the last; the
    same result.json as every step's."""
    import json

    from rerun.chunk import RrdReader

    from geocage.workflow.cache import Store
    from geocage.workflow.graph import build_graph
    from geocage.workflow.params import load_params

    store = Store(cup_run["store"])

    def shake(k: int):
        overrides = [f"verify.pose_every={k}"]
        assert run_pipeline(cup_run["params"], cup_run["store"], "--only", "verify", "--where", "hand=two_finger",
                            *[a for o in overrides for a in ("-P", o)], reports=tmp_path / f"r{k}") == 0
        params, base = load_params(cup_run["params"], overrides)
        [task] = [t for t in build_graph(params, base) if t.stage == "verify" and t.label["hand"] == "two_finger"]
        folder = store.path("verify", task.key)
        rows = sum(chunk.num_rows for chunk in RrdReader(folder / "recording.rrd").stream()
                   if str(chunk.entity_path) == "/verify/k01/s1/two_finger/S1/object" and not chunk.is_static)
        return json.loads((folder / "result.json").read_text()), rows

    every, rows_1 = shake(1)
    tenth, rows_10 = shake(10)
    assert every == tenth
    states = every["steps"] + 1  # the start and each simulated step
    assert rows_1 == states and rows_10 == len(set(range(0, states, 10)) | {states - 1}) < states


def test_grasp_record_is_the_objects_own_and_the_eye_looks_past_the_object(tmp_path):
    """Every object has a ``verify/k01/s4/schunk_sdh/S2``: the record (and so the placement eye)
    is the named object's, with its original's vertices; the eye takes the side along its
    direction where fewer of them stand between it and the ball."""
    import json
    from types import SimpleNamespace

    import trimesh

    from geocage.mesh.io import write_ply
    from geocage.reporting import blueprint
    from geocage.workflow.cache import Store
    from geocage.workflow.view import grasp_record

    store, tasks = Store(tmp_path), []
    for i, obj in enumerate(["pony", "cup"]):
        load = SimpleNamespace(stage="load", key=f"load{i}", inputs={})
        synthesize = SimpleNamespace(stage="synthesize", key=f"synth{i}", inputs={"original": load})
        tasks.append(SimpleNamespace(stage="verify", key=f"verify{i}", inputs={"grasp": synthesize},
                                     label={"object": obj, "sample": 1, "scale": 4.0, "hand": "schunk_sdh",
                                            "cage": "S2"}))
        store.path("synthesize", synthesize.key).mkdir(parents=True)
        (store.path("synthesize", synthesize.key) / "grasp.json").write_text(json.dumps(
            {"object": obj, "cage": "S2", "point": [0.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]}))
        # a block of the object on the +y side of the ball (the default side of this normal and up)
        block = trimesh.creation.box([0.4, 0.4, 0.4]).apply_translation([0.0, 0.9 if i else -0.9, 0.3])
        store.path("load", load.key).mkdir(parents=True)
        write_ply(store.path("load", load.key) / "mesh.ply", block.vertices, block.faces)
    pony, cup = (grasp_record(tasks, store, "verify/k01/s4/schunk_sdh/S2", obj) for obj in ("pony", "cup"))
    assert pony["object"] == "pony" and cup["object"] == "cup"
    assert len(pony["original_vertices"]) == 8 and pony["original_vertices"][:, 1].max() < 0
    # the default side is -y (normal x up): behind the pony's block, clear of the cup's
    assert blueprint.placement_position(pony)[1] > 0.5 and blueprint.placement_position(cup)[1] < -0.5
    del pony["original_vertices"]  # without the original: the default side
    assert blueprint.placement_position(pony)[1] < -0.5
    assert grasp_record(tasks, store, "verify/k01/s4/schunk_sdh/S2", "bunny") is None
