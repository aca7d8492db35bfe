"""What a DVC or Snakemake user relies on: status says why a task reruns, --where picks
tasks by label, partial runs leave reports/ alone, run.json says what made the reports."""

from __future__ import annotations

import json
import os

import pytest
from conftest import run_pipeline, stage_counts, write_params

from geocage.workflow import cache

NET_ONLY = {"hands": {"S2": ["net"], "S1": []}}


def _status(params, store, *args) -> str:
    import pipeline

    assert pipeline.main(["status", "--params", str(params), "--store", str(store), *args]) == 0


def test_status_names_the_parameter_the_input_and_the_code_file_that_changed(tmp_path, capsys, monkeypatch):
    params = write_params(tmp_path, ["cup"], samples=2)
    store = tmp_path / "derived"
    assert run_pipeline(params, store, "--until", "scores") == 0
    capsys.readouterr()

    _status(params, store, "--until", "scores")
    out = capsys.readouterr().out
    assert "remesh: 0 to compute, 2 cached" in out and "because" not in out

    # a parameter: old -> new, and the tasks downstream blame their input
    _status(params, store, "--until", "scores", "-P", "remesh.iterations=8", "--all")
    out = capsys.readouterr().out
    assert "remesh[cup, 1]: param iterations: 10 -> 8" in out
    assert "scores[cup, 2, 1]: input mesh (remesh[cup, 2]) changed" in out
    assert "noise: 0 to compute, 2 cached" in out
    _status(params, store, "--until", "scores", "-P", "remesh.iterations=8")  # grouped
    assert "2 because input mesh changed; e.g. scores[cup, 1, 1]" in capsys.readouterr().out

    # a code file of the stage (as an edit of stages/remesh.py would change it)
    sources = cache.stage_sources("remesh")
    edited = dict(sources, **{"stages/remesh.py": "0" * 64})
    fingerprint = cache.stage_fingerprint("remesh")
    monkeypatch.setitem(cache._SOURCE_FILES, "remesh", edited)
    monkeypatch.setitem(cache._SOURCE_HASHES, "remesh",
                        cache.canonical_json(dict(fingerprint, source="edited")))
    _status(params, store, "--until", "remesh")
    out = capsys.readouterr().out
    assert "remesh: 2 to compute, 0 cached" in out
    assert "2 because code stages/remesh.py changed; e.g. remesh[cup, 1]" in out

    # a library version (any release, not only a major one, changes the key)
    libs = dict(fingerprint["libraries"], gpytoolbox="0.0.1")
    monkeypatch.setitem(cache._SOURCE_FILES, "remesh", sources)
    monkeypatch.setitem(cache._SOURCE_HASHES, "remesh", cache.canonical_json(dict(fingerprint, libraries=libs)))
    monkeypatch.setattr("geocage.workflow.status.stage_libraries", lambda stage: libs if stage == "remesh"
                        else cache.stage_libraries(stage))
    _status(params, store, "--until", "remesh")
    out = capsys.readouterr().out
    assert f"library gpytoolbox {fingerprint['libraries']['gpytoolbox']} -> 0.0.1" in out


def test_dry_run_why_and_never_computed_and_removed(tmp_path, capsys):
    params = write_params(tmp_path, ["cup"])
    store = tmp_path / "derived"
    assert run_pipeline(params, store, "--dry-run", "--why", "--until", "noise") == 0
    out = capsys.readouterr().out
    assert "would compute noise[cup, 1]" in out and "because never computed" in out
    assert run_pipeline(params, store, "--until", "noise") == 0
    capsys.readouterr()
    [folder] = list((store / "noise").glob("[0-9a-f]*"))
    import shutil

    shutil.rmtree(folder)
    assert run_pipeline(params, store, "--dry-run", "--why", "--until", "noise") == 0
    assert "because its artefact was removed (gc or by hand)" in capsys.readouterr().out


def test_only_with_missing_inputs_counts_blocked_and_names_them(tmp_path, capsys):
    params = write_params(tmp_path, ["cup"])
    store = tmp_path / "derived"
    assert run_pipeline(params, store, "--until", "noise") == 0
    capsys.readouterr()
    assert run_pipeline(params, store, "--only", "remesh", "--dry-run") == 0
    out = capsys.readouterr().out
    assert "would not run remesh[cup, 1]: needs reconstruct[cup, 1], not cached" in out
    assert "remesh: 0 to compute, 0 cached, 1 blocked" in out
    assert run_pipeline(params, store, "--only", "remesh") == 1
    err = capsys.readouterr().err
    assert "not run remesh[cup, 1]: needs reconstruct[cup, 1], not cached" in err


def test_where_selects_tasks_by_label_and_what_they_need(tmp_path, capsys):
    params = write_params(tmp_path, ["cup"], samples=2, scales=(1, 8))
    store = tmp_path / "derived"
    assert run_pipeline(params, store, "--until", "scores", "--where", "sample=2,scale=8") == 0
    counts = stage_counts(capsys.readouterr().out)
    assert counts == {"load": (1, 0), "noise": (1, 0), "reconstruct": (1, 0), "remesh": (1, 0), "scores": (1, 0)}
    assert run_pipeline(params, store, "--until", "scores", "--where", "scale=1|8", "--dry-run") == 0
    out = capsys.readouterr().out
    assert "scores: 3 to compute, 1 cached" in out and "noise: 1 to compute, 1 cached" in out
    assert run_pipeline(params, store, "--only", "scores", "--where", "sample=1", "--dry-run") == 0
    assert "scores: 0 to compute, 0 cached, 2 blocked" in capsys.readouterr().out
    for where, message in [("sample=3", "no task has sample 3 (there are: 1, 2)"),
                           ("colour=red", "unknown label 'colour'"), ("scale", "expected LABEL=VALUE")]:
        assert run_pipeline(params, store, "--until", "scores", "--where", where) == 2
        assert message in capsys.readouterr().err


def test_a_partial_run_leaves_the_complete_reports_alone_and_says_where_it_went(tmp_path, capsys):
    params = write_params(tmp_path, ["cup"], extra=NET_ONLY)
    store, reports = tmp_path / "derived", tmp_path / "reports"
    assert run_pipeline(params, store, reports=reports) == 0
    record = json.loads((reports / "run.json").read_text())
    assert record["complete"] and record["partial_because"] == []
    assert record["tasks"]["verify"] == {"computed": 1, "cached": 0, "failed": 0, "blocked": 0}
    assert record["params"]["experiment"]["objects"] == ["cup"]
    assert record["environment"]["libraries"]["numpy"] == cache.library_version("numpy")
    assert record["environment"]["cpu"] and record["git"].keys() == {"commit", "dirty"}
    assert "table1.csv" in record["published"]
    published = {p.name: p.read_bytes() for p in reports.rglob("*") if p.is_file()}
    capsys.readouterr()

    assert run_pipeline(params, store, "--only", "aggregate", "-P", "aggregate.decimals=3", reports=reports) == 0
    err = capsys.readouterr().err
    assert "partial run (--only aggregate): reports go to" in err
    assert {p.name: p.read_bytes() for p in reports.rglob("*") if p.is_file() and "partial" not in p.parts} \
        == published
    latest = reports / "partial" / "latest"
    record = json.loads((latest / "run.json").read_text())
    assert not record["complete"] and record["partial_because"] == ["--only aggregate"]
    assert record["overrides"] == ["aggregate.decimals=3"]
    assert (latest / "table1.csv").is_file()
    # the partial run's recording still holds every cached task of the object
    from geocage.reporting.recording import recording_entities

    entities = recording_entities(latest / "recordings" / "cup.rrd")
    assert any(e.startswith("/verify/") for e in entities) and "/load/original" in entities


def test_failed_tasks_make_a_run_partial_and_debug_prints_the_traceback(tmp_path, capsys):
    garbage = tmp_path / "garbage.ply"
    garbage.write_bytes(os.urandom(2000))
    params = write_params(tmp_path, ["garbage"], object_specs={"garbage": {"path": str(garbage)}})
    store, reports = tmp_path / "derived", tmp_path / "reports"
    assert run_pipeline(params, store, reports=reports) == 1
    err = capsys.readouterr().err
    assert "FAILED load[garbage]" in err and "Traceback" not in err and "--debug prints" in err
    assert not (reports / "run.json").exists()
    record = json.loads((reports / "partial" / "latest" / "run.json").read_text())
    assert record["partial_because"][0].startswith("1 failed and ")
    assert run_pipeline(params, store, "--debug", reports=reports) == 1
    assert "Traceback (most recent call last)" in capsys.readouterr().err


@pytest.mark.parametrize("keep", [2])
def test_only_the_newest_partial_folders_are_kept(tmp_path, monkeypatch, keep):
    import pipeline

    monkeypatch.setattr(pipeline, "KEEP_PARTIAL", keep)
    folders = [pipeline.partial_folder(tmp_path) for _ in range(4)]
    assert [f.exists() for f in folders] == [False, False, True, True]
    assert os.readlink(tmp_path / "partial" / "latest") == folders[-1].name


def test_a_task_sent_with_other_code_is_refused_naming_the_file(tmp_path):
    from geocage.workflow import execute as execution

    task = cache.Task("noise", {"object": "cup", "sample": 1}, {"sigma": 0.01})
    spec = task.spec(tmp_path)
    spec["fingerprint"]["sources"]["stages/noise.py"] = "0" * 64
    with pytest.raises(execution.StageError, match="stages/noise.py differs from the client's"):
        execution.execute(spec)
    assert not (tmp_path / "noise").exists()  # refused before anything was written
