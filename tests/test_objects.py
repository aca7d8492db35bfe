"""Objects as people have them: folder and glob discovery with slugged names, per-object
overrides, and awkward meshes (split at UV seams, several components, holes, flipped
and inside-out faces, millimetres) that reach the scores with a warning for each repair."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from conftest import FAST, run_pipeline

from geocage.mesh.objects import discover, repair_orientation, slug
from geocage.workflow.params import ParamsError, load_params


@pytest.mark.parametrize("stem, name", [
    ("My Mug (2)", "my_mug_2"), ("bunny", "bunny"), ("YCB-003_cracker-box", "ycb_003_cracker_box"),
    ("__odd__name__", "odd_name"), ("Ünïcode mug", "n_code_mug"), ("x" * 80, "x" * 64),
])
def test_slug(stem, name):
    assert slug(stem) == name


def _touch(folder: Path, *names: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    box = trimesh.creation.box()
    for name in names:
        path = folder / name
        if path.suffix.lower() in (".obj", ".ply", ".stl", ".off"):
            box.export(path, file_type=path.suffix.lower()[1:])
        else:
            path.write_text("not a mesh")


def test_discover_a_folder_names_objects_by_slugged_stem(tmp_path):
    _touch(tmp_path / "mine", "My Mug (2).OBJ", "bunny.ply", "notes.txt", "Box.stl")
    (tmp_path / "mine" / "nested").mkdir()
    _touch(tmp_path / "mine" / "nested", "hidden.obj")  # not recursive
    found = discover("mine", tmp_path)
    assert found == {"box": "mine/Box.stl", "bunny": "mine/bunny.ply", "my_mug_2": "mine/My Mug (2).OBJ"}
    assert discover(["mine/*.ply", "mine/Box.stl"], tmp_path) == {"box": "mine/Box.stl", "bunny": "mine/bunny.ply"}


def test_discover_inside_an_installed_package():
    found = discover("pkg:pybullet_data/duck*.obj", Path("/"))
    assert found == {"duck": "pkg:pybullet_data/duck.obj", "duck_vhacd": "pkg:pybullet_data/duck_vhacd.obj"}


def test_discover_errors_name_the_pattern_or_files(tmp_path):
    _touch(tmp_path / "mine", "Mug.obj", "mug.PLY", "readme.txt")
    with pytest.raises(ValueError, match=r"Mug\.obj and .*mug\.PLY would both be object 'mug'"):
        discover("mine", tmp_path)
    with pytest.raises(ValueError, match=r"'missing' is neither a folder, a file nor a glob"):
        discover("missing", tmp_path)
    with pytest.raises(ValueError, match=r"'mine/\*\.stl' holds no mesh file"):
        discover("mine/*.stl", tmp_path)
    _touch(tmp_path / "odd", "___.obj")
    with pytest.raises(ValueError, match=r"___\.obj gives no usable object name"):
        discover("odd", tmp_path)


def _params(folder: Path, data: dict) -> Path:
    path = folder / "params.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_objects_dir_with_overrides_and_all(tmp_path):
    _touch(tmp_path / "mine", "Cup.obj", "duck.ply")
    path = _params(tmp_path, {
        "experiment": {"objects": "all", "scales": [1]},
        "objects_dir": "mine",
        "objects": {"duck": {"rotate": [90, 0, 0]},                          # an override of a found one
                    "dumbbells": {"path": str(Path(__file__).parent.parent / "data/raw/dumbbells.ply")}},
    })
    params, _ = load_params(path)
    assert params.experiment.objects == ["duck", "dumbbells", "cup"]  # listed first, found after, by name
    assert params.objects["duck"].path == "mine/duck.ply" and params.objects["duck"].rotate == (90.0, 0.0, 0.0)
    assert params.objects["cup"].path == "mine/Cup.obj"

    bad = _params(tmp_path, {"experiment": {"objects": "all", "scales": [1]}, "objects_dir": "mine",
                             "objects": {"duk": {"rotate": [90.0, 0.0, 0.0]}}})
    with pytest.raises(ParamsError, match=r"objects\.duk has no path, objects_dir has no mesh of that name "
                                          r"\(found: cup, duck\)"):
        load_params(bad)
    with pytest.raises(ParamsError, match=r"params\.yaml: objects_dir: 'elsewhere' is neither a folder"):
        load_params(_params(tmp_path, {"experiment": {"objects": "all", "scales": [1]}, "objects_dir": "elsewhere"}))


def test_repair_orientation_flips_disagreeing_faces_and_inside_out_parts():
    sphere = trimesh.creation.icosphere(2)
    faces = np.asarray(sphere.faces).copy()
    faces[[3, 10, 40]] = faces[[3, 10, 40]][:, ::-1]
    inside_out = trimesh.creation.icosphere(1).apply_translation([3.0, 0, 0])
    vertices = np.vstack([sphere.vertices, inside_out.vertices])
    faces = np.vstack([faces, np.asarray(inside_out.faces)[:, ::-1] + len(sphere.vertices)])
    fixed, done = repair_orientation(vertices, faces)
    assert done == {"flipped_faces": 3, "inverted_components": 1}
    mesh = trimesh.Trimesh(vertices, fixed, process=False)
    assert mesh.is_winding_consistent
    parts = mesh.split(only_watertight=True)
    assert len(parts) == 2 and all(part.volume > 0 for part in parts)
    again, nothing = repair_orientation(vertices, fixed)
    assert np.array_equal(again, fixed) and nothing == {"flipped_faces": 0, "inverted_components": 0}


def _uv_split(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Every face with its own three vertices, as texture seams leave a mesh."""
    return np.asarray(mesh.vertices)[mesh.faces].reshape(-1, 3), np.arange(3 * len(mesh.faces)).reshape(-1, 3)


def test_awkward_meshes_reach_the_scores_with_a_warning_for_each_repair(tmp_path, capsys):
    folder = tmp_path / "scans"
    folder.mkdir()
    # 1. split at UV seams (every face its own vertices), in millimetres
    v, f = _uv_split(trimesh.creation.icosphere(3))
    trimesh.Trimesh(v * 80.0, f, process=False).export(folder / "Seamed Ball (mm).obj")
    # 2. two components, some faces wound the other way
    a = trimesh.creation.capsule(height=1.0, radius=0.4, count=[16, 16])
    b = trimesh.creation.box(extents=[0.3, 0.3, 0.3]).apply_translation([0, 0, 1.2])
    two = trimesh.util.concatenate([a, b])
    faces = np.asarray(two.faces).copy()
    faces[::7] = faces[::7][:, ::-1]
    trimesh.Trimesh(two.vertices, faces, process=False).export(folder / "two_parts.ply")
    # 3. a hole, and inside out
    open_ball = trimesh.creation.icosphere(3)
    keep = open_ball.vertices[open_ball.faces].mean(axis=1)[:, 2] < 0.9
    trimesh.Trimesh(open_ball.vertices, np.asarray(open_ball.faces)[keep][:, ::-1], process=False).export(
        folder / "holey.stl")
    data = {"experiment": {"name": "awkward", "objects": "all", "scales": [1], "samples": 1, "seed": 7},
            "objects_dir": "scans", **{section: dict(values) for section, values in FAST.items()}}
    params = _params(tmp_path, data)
    assert run_pipeline(params, tmp_path / "derived", "--until", "scores") == 0
    err = capsys.readouterr().err
    assert "Seamed Ball (mm).obj: welded" in err and "texture seams" in err
    assert "two_parts.ply: has 2 connected components" in err
    assert "two_parts.ply: flipped" in err and "winding disagreed" in err
    assert "holey.stl: turned 1 inside-out part(s) outward" in err and "holey.stl: closed its holes" in err
    metas = [json.loads(p.read_text()) for p in (tmp_path / "derived" / "load").glob("*/meta.json")]
    by_object = {m["label"]["object"]: m for m in metas}
    assert set(by_object) == {"seamed_ball_mm", "two_parts", "holey"}
    assert by_object["seamed_ball_mm"]["summary"]["merged_vertices"] > 0
    assert by_object["two_parts"]["summary"]["flipped_faces"] > 0
    scores = [json.loads(p.read_text()) for p in (tmp_path / "derived" / "scores").glob("*/meta.json")]
    assert {m["label"]["object"] for m in scores} == {"seamed_ball_mm", "two_parts", "holey"}
    for meta in scores:
        assert meta["summary"]["vertices"] > 100
    for meta in metas:  # no folder of this machine in an artefact
        assert str(tmp_path) not in json.dumps(meta)


def test_units_matter_only_without_normalising(tmp_path, capsys):
    """Millimetres give the same object once normalised; with normalize: none a mesh far from
    unit size is warned about, because ball radii are then in the file's units."""
    folder = tmp_path / "mm"
    folder.mkdir()
    ball = trimesh.creation.icosphere(2)
    trimesh.Trimesh(ball.vertices * 120.0, ball.faces, process=False).export(folder / "ball_mm.ply")
    ball.export(folder / "ball_m.ply")
    data = {"experiment": {"name": "units", "objects": "all", "scales": [1], "samples": 1, "seed": 7},
            "objects_dir": "mm"}
    assert run_pipeline(_params(tmp_path, data), tmp_path / "derived", "--until", "load") == 0
    assert "file units" not in capsys.readouterr().err
    meshes = {json.loads((p / "meta.json").read_text())["label"]["object"]: trimesh.load(p / "mesh.ply")
              for p in (tmp_path / "derived" / "load").iterdir() if (p / "meta.json").is_file()}
    assert np.allclose(meshes["ball_mm"].vertices, meshes["ball_m"].vertices)
    data["objects"] = {"ball_mm": {"normalize": "none"}}
    assert run_pipeline(_params(tmp_path, data), tmp_path / "derived", "--until", "load") == 0
    err = capsys.readouterr().err
    assert "ball_mm.ply: not normalised (normalize: none) and 120 file units from the origin" in err
    assert "ball_m.ply" not in err


def test_overlapping_closed_components_are_joined_into_their_union():
    from geocage.mesh.objects import join_components

    a = trimesh.creation.icosphere(2)
    b = trimesh.creation.icosphere(2).apply_translation([1.2, 0, 0])      # overlaps a
    c = trimesh.creation.box(extents=[0.2, 0.2, 0.2]).apply_translation([5.0, 0, 0])  # apart
    mesh = trimesh.util.concatenate([a, b, c])
    v, f, done = join_components(np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.int64))
    assert done == {"joined_components": 3, "components_after_join": 2}
    union = trimesh.Trimesh(v, f, process=False)
    assert union.is_watertight
    assert union.volume < a.volume + b.volume + c.volume - 0.1                # the overlap counted once
    apart = trimesh.util.concatenate([a, c])
    v2, f2, nothing = join_components(np.asarray(apart.vertices), np.asarray(apart.faces, dtype=np.int64))
    assert nothing == {"joined_components": 0, "components_after_join": 2} and np.array_equal(f2, apart.faces)
