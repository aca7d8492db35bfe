"""The cached pipeline: reruns, invalidation, interrupted writes, bad params, bad meshes, recordings."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import ROOT, run_pipeline, stage_counts, write_params

from geocage.reporting.recording import recording_entities
from geocage.workflow.cache import Store


def test_rerun_computes_nothing_and_param_change_recomputes_only_downstream(tmp_path, capsys):
    params = write_params(tmp_path, ["cup"], samples=2)
    store = tmp_path / "derived"
    assert run_pipeline(params, store, "--until", "remesh") == 0
    first = stage_counts(capsys.readouterr().out)
    assert first == {"load": (1, 0), "noise": (2, 0), "reconstruct": (2, 0), "remesh": (2, 0)}

    assert run_pipeline(params, store, "--until", "remesh") == 0
    second = stage_counts(capsys.readouterr().out)
    assert second == {"load": (0, 1), "noise": (0, 2), "reconstruct": (0, 2), "remesh": (0, 2)}

    assert run_pipeline(params, store, "--until", "remesh", "-P", "remesh.iterations=8") == 0
    third = stage_counts(capsys.readouterr().out)
    assert third == {"load": (0, 1), "noise": (0, 2), "reconstruct": (0, 2), "remesh": (2, 0)}

    # --force STAGE recomputes that stage only; --dry-run computes nothing
    assert run_pipeline(params, store, "--until", "remesh", "--force", "noise") == 0
    assert stage_counts(capsys.readouterr().out)["noise"] == (2, 0)
    assert run_pipeline(params, store, "--dry-run", "-P", "noise.sigma=0.02") == 0
    out = capsys.readouterr().out
    assert "noise: 2 to compute, 0 cached" in out and "load: 0 to compute, 1 cached" in out
    assert len(list((store / "noise").glob("[0-9a-f]*"))) == 2  # nothing new was written


def test_artefacts_are_ply_json_and_meta_records_figures(tmp_path):
    params = write_params(tmp_path, ["cup"])
    store = tmp_path / "derived"
    assert run_pipeline(params, store, "--until", "remesh") == 0
    [folder] = list((store / "remesh").glob("[0-9a-f]*"))
    meta = json.loads((folder / "meta.json").read_text())
    assert set(meta["files"]) == {"mesh.ply", "recording.rrd"}
    summary = meta["summary"]
    for key in ("vertices", "edge_mean", "edge_std", "edge_max_deviation", "euler", "watertight", "genus"):
        assert key in summary
    assert meta["libraries"]["gpytoolbox"] != "absent"
    assert (folder / "mesh.ply").read_bytes().startswith(b"ply\nformat binary_little_endian")


def test_noise_is_deterministic_per_seed_object_and_sample(tmp_path):
    params = write_params(tmp_path, ["cup"], samples=2)
    a, b = tmp_path / "a", tmp_path / "b"
    assert run_pipeline(params, a, "--until", "noise") == 0
    assert run_pipeline(params, b, "--until", "noise") == 0
    files_a = sorted((a / "noise").glob("*/points.ply"))
    files_b = sorted((b / "noise").glob("*/points.ply"))
    assert [f.read_bytes() for f in files_a] == [f.read_bytes() for f in files_b]
    assert files_a[0].read_bytes() != files_a[1].read_bytes()  # samples differ


def test_killed_task_leaves_nothing_that_is_trusted(tmp_path):
    params = write_params(tmp_path, ["cup"])
    store = tmp_path / "derived"
    env = dict(os.environ, GEOCAGE_TEST_DELAY="remesh=60")
    cmd = [sys.executable, str(ROOT / "pipeline.py"), "--params", str(params), "--store", str(store),
           "--reports", str(tmp_path / "reports"), "--jobs", "1", "--no-progress", "--until", "remesh"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline and not list((store / "remesh" / ".tmp").glob("*/mesh.ply")):
        time.sleep(0.2)
    assert list((store / "remesh" / ".tmp").glob("*/mesh.ply")), "remesh never started writing"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not list((store / "remesh").glob("[0-9a-f]*")), "a killed task left an artefact"
    result = subprocess.run(cmd[:-2] + ["--until", "remesh"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    counts = stage_counts(result.stdout)
    assert counts["remesh"] == (1, 0) and counts["reconstruct"] == (0, 1)


def test_damaged_artefact_is_detected_and_recomputed(tmp_path, capsys):
    params = write_params(tmp_path, ["cup"])
    store = tmp_path / "derived"
    assert run_pipeline(params, store, "--until", "remesh") == 0
    capsys.readouterr()
    [mesh] = list((store / "reconstruct").glob("*/mesh.ply"))
    data = mesh.read_bytes()
    mesh.write_bytes(data[: len(data) // 2])
    assert Store(store).check("reconstruct", mesh.parent.name) is not None
    assert run_pipeline(params, store, "--until", "remesh") == 0
    captured = capsys.readouterr()
    assert "damaged artefact for reconstruct[cup, 1]" in captured.err
    assert stage_counts(captured.out)["reconstruct"] == (1, 0)
    assert mesh.read_bytes() == data  # recomputed identically


@pytest.mark.parametrize("override, expected", [
    ("noise.sigmaa=0.1", "noise.sigmaa: unknown key"),
    ("noise.sigma=abc", "noise.sigma: Input should be a valid number"),
    ("noise.sigma=-1", "noise.sigma: Input should be greater than or equal to 0"),
    ("experiment.samples=0", "experiment.samples: Input should be greater than or equal to 1"),
    ("remesh.target_vertices=50", "remesh.target_vertices: Input should be greater than or equal to 100"),
    ("experiment.scales=[1,-2]", "experiment.scales"),
    ("experiment.objects=[cup,teapot]", "'teapot', which is not in objects"),
    ("objects.cup.path=nowhere/cup.ply", "objects.cup.path: mesh file"),
    ("hands.S2=[net,robot]", "hands.S2: Value error, no hand 'robot': not 'net' and no file"),
    ("verify.friction=-1", "verify.friction: Input should be greater than or equal to 0"),
    ("scores.geodesic=exact", "scores.geodesic: Input should be 'hops', 'edges' or 'heat'"),
])
def test_bad_params_stop_before_any_work(tmp_path, capsys, override, expected):
    params = write_params(tmp_path, ["cup"])
    store = tmp_path / "derived"
    assert run_pipeline(params, store, "-P", override) == 2
    err = capsys.readouterr().err
    assert expected in err and str(params) in err
    assert not store.exists()


def test_bad_mesh_fails_alone_and_run_exits_nonzero(tmp_path, capsys):
    garbage = tmp_path / "garbage.ply"
    garbage.write_bytes(os.urandom(2000))
    nan_mesh = tmp_path / "nan.obj"
    nan_mesh.write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    specs = {"garbage": {"path": str(garbage)}, "nanmesh": {"path": str(nan_mesh)}, "empty": {"path": str(empty)}}
    params = write_params(tmp_path, ["garbage", "cup", "nanmesh", "empty"], object_specs=specs)
    store = tmp_path / "derived"
    assert run_pipeline(params, store, "--until", "noise") == 1
    captured = capsys.readouterr()
    assert "load: 1 computed" in captured.out and "noise: 1 computed" in captured.out
    assert f"{garbage}: cannot be read as a mesh" in captured.err
    assert f"{nan_mesh}: 1 vertices have NaN or infinite coordinates" in captured.err
    assert f"{empty}: mesh file is empty" in captured.err
    assert "FAILED load[garbage]" in captured.err


def test_open_surface_gets_a_warning_naming_it(tmp_path, capsys):
    import trimesh

    open_box = trimesh.creation.box().subdivide()
    open_box.update_faces(np.arange(len(open_box.faces)) > 3)
    path = tmp_path / "open_box.obj"
    open_box.export(path)
    params = write_params(tmp_path, ["openbox"], object_specs={"openbox": {"path": str(path)}})
    assert run_pipeline(params, tmp_path / "derived", "--until", "load") == 0
    err = capsys.readouterr().err
    assert f"{path.name}: closed its holes (6 boundary edges) with new faces" in err
    assert "not a closed manifold surface" not in err  # it is one now


def test_recordings_hold_the_stage_entities_and_merge_per_object(tmp_path):
    params = write_params(tmp_path, ["cup"])
    store, reports = tmp_path / "derived", tmp_path / "reports"
    assert run_pipeline(params, store, "--until", "remesh", reports=reports) == 0
    merged = reports / "partial" / "latest" / "recordings" / "cup.rrd"  # a partial run publishes aside
    entities = recording_entities(merged)
    for entity in ("/load/original", "/noise/k01/points", "/reconstruct/k01/mesh", "/remesh/k01/mesh",
                   "/remesh/k01/edge_lengths"):
        assert entity in entities, entities
    [task_rrd] = list((store / "remesh").glob("*/recording.rrd"))
    assert recording_entities(task_rrd) == {"/remesh/k01/mesh", "/remesh/k01/edge_lengths"}


def test_scores_stage_writes_rankings_balls_and_recordings(tmp_path):
    params = write_params(tmp_path, ["cup"], scales=(1, 8))
    store, reports = tmp_path / "derived", tmp_path / "reports"
    assert run_pipeline(params, store, "--until", "scores", reports=reports) == 0
    folders = list((store / "scores").glob("[0-9a-f]*"))
    assert len(folders) == 2
    for folder in folders:
        meta = json.loads((folder / "meta.json").read_text())
        with np.load(folder / "scores.npz", allow_pickle=False) as data:
            n = len(data["sphere_score"])
            for key in ("gauss_curvature", "winding", "concave"):
                assert data[key].shape == (n,)
            ranking = data["sphere_ranking"]
            eligible = ~data["concave"] & ~data["bends_toward_hand"]  # the holdable default
            assert eligible[ranking].all()
            assert meta["summary"]["best_sphere_vertex"] == ranking[0]
            assert data["sphere_score"][ranking[0]] == data["sphere_score"][eligible].max()
            assert data["circle_ranking"][0] == meta["summary"]["best_circle_vertex"]
            assert ranking[0] in data["sphere_ball"]
            assert np.pi - 1e-9 <= data["winding_endpoints"].min() and data["winding_endpoints"].max() <= 2 * np.pi
            # holdable: closed rings that neither go round Z nor are handles keep their swept angle
            assert 0 <= data["winding"].min() and data["winding"].max() <= 2 * np.pi + 1e-9
            assert (data["winding"] <= data["winding_endpoints"] + 1e-12).all()
        scale = meta["label"]["scale"]
        assert abs(meta["summary"]["radius"] - np.pi / scale) < 1e-12
        entities = recording_entities(folder / "recording.rrd")
        base = f"/scores/k01/s{scale:g}"
        for name in ("sphere_score", "winding", "best_S2/1", "best_S2/5", "best_S1/1", "best_S1/path"):
            assert f"{base}/{name}" in entities, entities


def test_a_bad_override_is_named_not_the_file(tmp_path, capsys):
    params = write_params(tmp_path, ["cup"])
    assert run_pipeline(params, tmp_path / "derived", "-P", "noise.sigma=0.02", "-P", "noise.sigmaa=0.1") == 2
    err = capsys.readouterr().err
    assert "-P noise.sigmaa=0.1: noise.sigmaa: unknown key" in err
    assert "noise.sigma=0.02" not in err  # the good override is not blamed


def test_a_failed_recording_merge_is_a_warning(tmp_path, monkeypatch):
    from geocage.reporting import recording
    from geocage.workflow import publish
    from geocage.workflow.cache import Store, Task

    task = Task("load", {"object": "cup"}, {"x": 1})
    folder = Store(tmp_path / "store").path("load", task.key)
    folder.mkdir(parents=True)
    (folder / "recording.rrd").write_bytes(b"")

    def broken(*args, **kwargs):
        raise FileNotFoundError("rerun: no such file")

    monkeypatch.setattr(recording, "merge_recordings", broken)
    messages = []
    merged = publish.merge_object_recordings([task], Store(tmp_path / "store"), tmp_path / "out", "x",
                                              log=messages.append)
    assert merged == []
    assert any("warning: the recordings of cup were not merged" in m for m in messages)


def test_a_merged_recording_of_the_same_tasks_is_reused_not_merged_again(tmp_path, monkeypatch):
    """A partial rerun with nothing changed links the earlier run's merged file (same bytes,
    layout included) instead of running rerun twice per object; other tasks merge anew."""
    import os

    from geocage.reporting import blueprint, recording
    from geocage.workflow import publish
    from geocage.workflow.cache import Store, Task

    store = Store(tmp_path / "store")
    tasks = [Task("load", {"object": "cup"}, {"x": i}) for i in range(2)]
    for task in tasks:
        store.path("load", task.key).mkdir(parents=True)
        (store.path("load", task.key) / "recording.rrd").write_bytes(b"task")
    calls = []

    def fake_merge(paths, output, recording_id):  # as recording.merge_recordings: a new file put in place
        calls.append(("merge", len(paths)))
        tmp = output.with_name(output.name + ".tmp")
        tmp.write_bytes(b"merged %d" % len(paths))
        os.replace(tmp, output)

    monkeypatch.setattr(recording, "merge_recordings", fake_merge)
    monkeypatch.setattr(blueprint, "attach_blueprint", lambda rrd, *a: calls.append(("layout", rrd.name)))
    first, second, third = (tmp_path / name / "recordings" for name in ("complete", "partial1", "partial2"))
    assert publish.merge_object_recordings(tasks, store, first, "x") == [first / "cup.rrd"]
    assert calls == [("merge", 2), ("layout", "cup.rrd")]
    messages = []
    assert publish.merge_object_recordings(tasks, store, second, "x", log=messages.append,
                                            reuse=[tmp_path / "missing", first]) == [second / "cup.rrd"]
    assert len(calls) == 2 and (second / "cup.rrd").read_bytes() == b"merged 2"
    assert (second / ".cup.rrd.sources").read_text() == (first / ".cup.rrd.sources").read_text()
    assert messages == ["cup: the same 2 recordings as an earlier run's merged file, reused"]
    # a different set of task recordings is merged, whatever the earlier folders hold
    assert publish.merge_object_recordings(tasks[:1], store, third, "x", reuse=[first, second])
    assert calls[2:] == [("merge", 1), ("layout", "cup.rrd")] and (third / "cup.rrd").read_bytes() == b"merged 1"
    # replacing the complete run's file later leaves the linked copy as it was
    assert publish.merge_object_recordings(tasks[:1], store, first, "x")
    assert (first / "cup.rrd").read_bytes() == b"merged 1" and (second / "cup.rrd").read_bytes() == b"merged 2"


def test_stdout_holds_only_the_pipelines_own_output(tmp_path):
    """PyBullet's import banner goes to stderr, in the pipeline and in its workers."""
    import subprocess
    import sys

    from conftest import ROOT

    params = write_params(tmp_path, ["cup"])
    result = subprocess.run([sys.executable, str(ROOT / "pipeline.py"), "--params", str(params), "--store",
                             str(tmp_path / "derived"), "--dry-run"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "pybullet build time" not in result.stdout
    assert result.stdout.splitlines()[-1].startswith("aggregate: 1 to compute")


def test_show_prints_a_tasks_folder_summary_and_recording_entity(tmp_path, capsys):
    import pipeline

    params = write_params(tmp_path, ["cup"])
    store = tmp_path / "derived"
    assert run_pipeline(params, store, "--until", "scores") == 0
    capsys.readouterr()
    common = ["--params", str(params), "--store", str(store), "--reports", str(tmp_path / "reports")]
    assert pipeline.main(["show", "scores[cup,1,1]", *common]) == 0
    out = capsys.readouterr().out
    assert "task:      scores[cup, 1, 1]" in out and "(cached)" in out
    assert "inputs:    mesh = remesh[cup, 1]" in out
    assert "entity scores/k01/s1" in out and "cup.rrd" in out
    assert "best_sphere_score_pi" in out  # the meta.json summary
    assert pipeline.main(["show", "verify[cup, 1, 1, robot, S2]", *common]) == 2
    assert "no task 'verify[cup, 1, 1, robot, S2]'" in capsys.readouterr().err


def test_gc_removes_only_what_no_params_reach(tmp_path, capsys):
    import pipeline
    from geocage.workflow.cache import Store

    params = write_params(tmp_path, ["cup"])
    store = tmp_path / "derived"
    assert run_pipeline(params, store, "--until", "remesh") == 0
    assert run_pipeline(params, store, "--until", "remesh", "-P", "noise.sigma=0.02") == 0
    before = set(Store(store).iter_artefacts())
    assert len(before) == 1 + 2 * 3  # load, and noise, reconstruct, remesh for each sigma
    common = ["--params", str(params), "--store", str(store)]
    capsys.readouterr()
    assert pipeline.main(["gc", *common, "--dry-run"]) == 0
    assert "would remove 3 artefact(s)" in capsys.readouterr().out
    assert set(Store(store).iter_artefacts()) == before
    # what an ablation's override reaches is kept on request
    assert pipeline.main(["gc", *common, "--keep-override", "noise.sigma=0.02"]) == 0
    assert "removed 0 artefact(s)" in capsys.readouterr().out
    # a task whose lock is held (running) is not touched
    other = sorted(before - {(s, k) for s, k in before if s == "load"})
    held_stage, held_key = next((s, k) for s, k in other if (store / s / k / "meta.json").read_text().find('"sigma": 0.02') > 0)
    with Store(store).lock(held_stage, held_key):
        assert pipeline.main(["gc", *common]) == 0
    assert "removed 2 artefact(s)" in capsys.readouterr().out
    after = set(Store(store).iter_artefacts())
    assert (held_stage, held_key) in after and len(after) == 1 + 3 + 1
    assert run_pipeline(params, store, "--until", "remesh") == 0  # the current params' artefacts are all there
    assert "remesh: 0 computed, 1 cached" in capsys.readouterr().out
