"""Which task starts first, and when a pool of workers is not worth starting."""

from __future__ import annotations

import pytest
from conftest import ROOT

from geocage.workflow import scheduling
from geocage.workflow.cache import Store
from geocage.workflow.graph import build_graph
from geocage.workflow.params import load_params
from geocage.workflow.run import run_graph


def default_graph():
    params, base = load_params(ROOT / "params.yaml")
    return build_graph(params, base)


def test_bottom_level_starts_the_long_chains_first():
    tasks = default_graph()
    level = scheduling.bottom_levels(tasks)
    by_stage = {}
    for task in tasks:
        by_stage.setdefault(task.stage, []).append(level[task.key])
    # CoACD feeds every grasp of its object: it outranks a whole noise -> remesh chain
    assert min(by_stage["decompose"]) > max(by_stage["noise"])
    # a task always ranks above what it feeds
    for task in tasks:
        for dep in task.inputs.values():
            assert level[dep.key] > level[task.key]
    # closed nets at scale 1 are the longest verify tasks
    closed = [level[t.key] for t in tasks if t.stage == "verify" and t.label["hand"] == "net"
              and t.label["scale"] == 1.0]
    others = [level[t.key] for t in tasks if t.stage == "verify" and t.label["hand"] != "net"]
    assert min(closed) > max(others)


def test_auto_jobs_starts_no_pool_for_a_handful_of_short_tasks():
    tasks = default_graph()
    scores = [t for t in tasks if t.stage == "scores"][:3]
    assert scheduling.auto_jobs(scores, cores=2) == 1
    assert scheduling.auto_jobs(tasks, cores=2) == 2
    assert scheduling.auto_jobs(tasks, cores=1) == 1


def test_the_pool_runs_ready_tasks_by_priority(tmp_path, monkeypatch):
    """With one worker slot the order of computation is the order of bottom levels."""
    from geocage.workflow import run as workflow

    tasks = [t for t in default_graph() if t.stage in ("load", "noise", "decompose")][:9]
    started = []

    def fake_execute(spec, force):
        started.append(spec["stage"])
        return {"status": "computed", "wall_time": 0.0, "warnings": []}

    monkeypatch.setattr(workflow, "execute_safely", fake_execute)
    report = run_graph(tasks, Store(tmp_path / "store"), jobs=1, progress=False)
    assert report.ok
    # per object: load first (everything needs it), then decompose (20 s estimated) before its noise tasks
    for first, second in zip(started, started[1:]):
        if first == "noise":
            assert second != "decompose"
    assert started[0] == "load" and started.index("decompose") < started.index("noise")


@pytest.mark.parametrize("value, expected", [("auto", None), ("3", 3)])
def test_jobs_takes_a_number_or_auto(value, expected):
    import pipeline

    assert pipeline.parse_args(["--jobs", value]).jobs == expected


def test_jobs_rejects_zero(capsys):
    import pipeline

    with pytest.raises(SystemExit):
        pipeline.parse_args(["--jobs", "0"])
    assert "must be >= 1 or auto" in capsys.readouterr().err


@pytest.mark.parametrize("until, stages", [
    ("scores", {"load", "noise", "reconstruct", "remesh", "scores"}),  # no CoACD: scores never reads it
    ("decompose", {"load", "decompose"}),  # and no noise -> remesh chains
    ("verify", {"load", "noise", "reconstruct", "remesh", "decompose", "scores", "synthesize", "verify"}),
])
def test_until_runs_a_stage_and_exactly_what_it_needs(until, stages):
    from geocage.workflow.selection import select

    tasks = default_graph()
    chosen = select(tasks, until=until)
    assert {t.stage for t in chosen} == stages
    keys = {t.key for t in chosen}
    for task in chosen:  # closed under inputs, and in graph order
        assert all(dep.key in keys for dep in task.inputs.values())
    order = [t.key for t in tasks if t.key in keys]
    assert [t.key for t in chosen] == order
    assert len([t for t in chosen if t.stage == until]) == len([t for t in tasks if t.stage == until])


def test_until_scores_dry_run_lists_no_decompose(tmp_path, capsys):
    from conftest import write_params

    import pipeline

    params = write_params(tmp_path, ["cup"], samples=2)
    assert pipeline.main(["--params", str(params), "--store", str(tmp_path / "derived"), "--until", "scores",
                          "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "scores: 2 to compute" in out and "decompose" not in out


def test_only_names_each_missing_input_in_the_run_and_the_dry_run(tmp_path, capsys):
    from conftest import write_params

    import pipeline

    params = write_params(tmp_path, ["cup"])
    common = ["--params", str(params), "--store", str(tmp_path / "derived"), "--only", "scores", "--no-progress"]
    assert pipeline.main([*common, "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "would not run scores[cup, 1, 1]: needs remesh[cup, 1], not cached" in out
    assert "scores: 0 to compute, 0 cached, 1 blocked" in out
    assert pipeline.main(common) == 1
    err = capsys.readouterr().err
    assert "not run scores[cup, 1, 1]: needs remesh[cup, 1], not cached" in err


class KilledWorker(Exception):
    """Stands for distributed's exception of that name (run.py knows it by its name)."""


class _FakeCluster:
    """An executor like a Dask cluster's: ``killer`` takes down every worker it runs on, and
    ``bystander`` was held by such a worker once (distributed then gives up on it too)."""

    def __init__(self, killer: str, bystander: str):
        self.killer, self.bystander, self.submitted = killer, bystander, []

    def submit(self, fn, spec, force):
        import concurrent.futures as cf

        future = cf.Future()
        self.submitted.append(spec["name"])
        if spec["name"] == self.killer or (spec["name"] == self.bystander and self.submitted.count(spec["name"]) == 1):
            future.set_exception(KilledWorker(f"attempted to run task {spec['name']!r} on 2 different workers"))
        else:
            future.set_result({"status": "computed", "wall_time": 0.0, "warnings": []})
        return future


def test_a_task_a_cluster_gave_up_on_runs_again_alone_and_only_the_killer_fails(tmp_path):
    tasks = [t for t in default_graph() if t.stage == "load"]
    killer, bystander = tasks[0].name, tasks[1].name
    cluster = _FakeCluster(killer, bystander)
    report = run_graph(tasks, Store(tmp_path / "store"), executor=cluster, progress=False, log=lambda *_: None)
    assert [name for name, _ in report.failed] == [killer]
    assert "died every time the cluster ran it, alone too" in report.failed[0][1]
    assert report.computed == {"load": len(tasks) - 1}  # the bystander too, on its second run
    assert cluster.submitted.count(killer) == 2 and cluster.submitted.count(bystander) == 2
