"""Reliability: awkward meshes, escaping names, library versions, cache checks, kills in every stage."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
from conftest import ROOT, run_pipeline, stage_counts, write_params

from geocage.mesh.io import read_ply
from geocage.workflow import cache

# in the order a serial run starts them
ALL_STAGES = ["load", "decompose", "noise", "reconstruct", "remesh", "scores", "synthesize", "verify", "certify",
              "aggregate"]
SMALL = {"hands": {"S2": ["net"], "S1": ["net"]}, "verify": {"motions": 1},
         "certify": {"max_checks": 2000, "energy_checks": 500, "rollout_steps": 60},
         "decompose": {"max_faces": 2000, "mcts_iterations": 40, "resolution": 1000}}


def _load_summary(store: Path) -> dict:
    [meta] = list((store / "load").glob("*/meta.json"))
    return json.loads(meta.read_text())


def test_zero_area_and_duplicate_faces_are_dropped_and_reported(tmp_path, capsys):
    sphere = trimesh.creation.icosphere(3)
    faces = np.vstack([sphere.faces, sphere.faces[:5], [[0, 0, 1], [2, 2, 2]]])
    path = tmp_path / "dirty.ply"
    trimesh.Trimesh(sphere.vertices, faces, process=False).export(path)
    params = write_params(tmp_path, ["dirty"], object_specs={"dirty": {"path": str(path)}})
    assert run_pipeline(params, tmp_path / "derived", "--until", "remesh") == 0
    assert "dropped 2 zero-area and 5 duplicate faces" in capsys.readouterr().err
    summary = _load_summary(tmp_path / "derived")["summary"]
    assert summary["closed_manifold"] and summary["faces"] == len(sphere.faces)


def test_non_manifold_and_multi_component_meshes_are_warned_and_still_reconstructed(tmp_path, capsys):
    a = trimesh.creation.icosphere(3)
    b = trimesh.creation.icosphere(3).apply_translation([3.0, 0, 0])
    fin = trimesh.Trimesh(np.vstack([a.vertices, [[0, 0, 2.0]]]),
                          np.vstack([a.faces, [[a.faces[0][0], a.faces[0][1], len(a.vertices)]]]), process=False)
    two = trimesh.util.concatenate([a, b])
    specs = {"fin": {"path": str(tmp_path / "fin.ply")}, "two": {"path": str(tmp_path / "two.ply")}}
    fin.export(specs["fin"]["path"])
    two.export(specs["two"]["path"])
    params = write_params(tmp_path, ["fin", "two"], object_specs=specs)
    assert run_pipeline(params, tmp_path / "derived", "--until", "remesh") == 0
    err = capsys.readouterr().err
    assert "fin.ply: not a closed manifold surface (2 boundary edges, 1 non-manifold edges)" in err
    assert "two.ply: has 2 connected components" in err


def test_a_mesh_100_times_larger_is_normalised_to_the_same_object(tmp_path):
    big = trimesh.load(ROOT / "data" / "raw" / "cup.ply", process=False)
    big.apply_scale(100.0)
    big.export(tmp_path / "bigcup.ply")
    specs = {"bigcup": {"path": str(tmp_path / "bigcup.ply")}}
    params = write_params(tmp_path, ["cup", "bigcup"], object_specs=specs)
    assert run_pipeline(params, tmp_path / "derived", "--until", "load") == 0
    meshes = {}
    for folder in (tmp_path / "derived" / "load").glob("[0-9a-f]*"):
        label = json.loads((folder / "meta.json").read_text())["label"]["object"]
        meshes[label] = read_ply(folder / "mesh.ply")[0]
    assert np.abs(meshes["cup"] - meshes["bigcup"]).max() < 1e-6  # nsphere solver tolerance
    assert abs(np.linalg.norm(meshes["bigcup"], axis=1).max() - 1.0) < 1e-6


@pytest.mark.parametrize("name", ["../evil", "a/b", "UPPER", "", "x" * 70])
def test_object_names_cannot_escape_the_store(tmp_path, capsys, name):
    params = write_params(tmp_path, ["cup"])
    text = params.read_text().replace("cup:", f"{json.dumps(name)}:", 1).replace("[cup]", f"[{json.dumps(name)}]")
    params.write_text(text)
    assert run_pipeline(params, tmp_path / "derived") == 2
    assert "must match" in capsys.readouterr().err
    assert not (tmp_path / "derived").exists()


def test_any_library_version_change_invalidates_only_the_stages_using_it(monkeypatch):
    before = cache.Task("remesh", {"object": "cup"}, {"x": 1}).key
    before_noise = cache.Task("noise", {"object": "cup"}, {"x": 1}).key
    real = cache.library_version
    patch = real("gpytoolbox").rsplit(".", 1)[0] + ".999"  # a patch release: results may move too
    for version in ("99.0.0", patch):
        monkeypatch.setattr(cache, "library_version", lambda n, v=version: v if n == "gpytoolbox" else real(n))
        monkeypatch.setattr(cache, "_SOURCE_HASHES", {})
        assert cache.Task("remesh", {"object": "cup"}, {"x": 1}).key != before
        assert cache.Task("noise", {"object": "cup"}, {"x": 1}).key == before_noise
    monkeypatch.setattr(cache, "library_version", real)
    monkeypatch.setattr(cache, "_SOURCE_HASHES", {})
    assert cache.Task("remesh", {"object": "cup"}, {"x": 1}).key == before


def test_check_cache_reports_edited_files(tmp_path, capsys):
    params = write_params(tmp_path, ["cup"])
    store = tmp_path / "derived"
    assert run_pipeline(params, store, "--until", "noise") == 0
    import pipeline

    capsys.readouterr()
    assert pipeline.main(["--store", str(store), "--check-cache"]) == 0
    assert "checked 2 artefact(s)" in capsys.readouterr().out
    [points] = list((store / "noise").glob("*/points.ply"))
    data = bytearray(points.read_bytes())
    data[-1] ^= 0xFF
    points.write_bytes(bytes(data))
    assert pipeline.main(["--store", str(store), "--check-cache"]) == 1
    out = capsys.readouterr().out
    assert f"{points} does not match the hash recorded in meta.json" in out and "1 damaged" in out


def _files(store: Path) -> dict[str, bytes]:
    return {p.relative_to(store).as_posix(): p.read_bytes()
            for p in sorted(store.glob("*/[0-9a-f]*/*"))
            if p.name not in ("meta.json", "recording.rrd", "timings.csv")}


def test_sigkill_in_every_stage_then_rerun_gives_the_uninterrupted_results(tmp_path):
    params = write_params(tmp_path, ["cup"], extra=SMALL)
    reference = tmp_path / "reference"
    assert run_pipeline(params, reference, reports=tmp_path / "reports-reference") == 0
    expected = _files(reference)
    store = tmp_path / "killed"
    cmd = [sys.executable, str(ROOT / "pipeline.py"), "--params", str(params), "--store", str(store),
           "--reports", str(tmp_path / "reports"), "--jobs", "1", "--no-progress"]
    rng = np.random.default_rng(0)
    for stage in ALL_STAGES:
        env = dict(os.environ, GEOCAGE_TEST_DELAY=f"{stage}=30")
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.time() + 120
        while time.time() < deadline and not list((store / stage / ".tmp").glob("*/recording.rrd")):
            time.sleep(0.05)
        time.sleep(rng.uniform(0.0, 0.5))  # a random moment while the task is open
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        assert not list((store / stage).glob("[0-9a-f]*")), f"killed {stage} task left an artefact"
    result = subprocess.run(cmd, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert _files(store) == expected
    assert stage_counts(result.stdout)["aggregate"] == (1, 0)
    assert (tmp_path / "reports" / "results.csv").read_bytes() == \
        (tmp_path / "reports-reference" / "results.csv").read_bytes()
