"""Parallel execution: a process pool, a real Dask cluster, and two pipelines on one cache."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import ROOT, run_pipeline, stage_counts, write_params

from geocage.workflow.cache import Store

SMALL = {"hands": {"S2": ["net"], "S1": ["net"]}, "verify": {"motions": 2},
         "certify": {"max_checks": 2000, "energy_checks": 500, "rollout_steps": 60},
         "decompose": {"max_faces": 2000, "mcts_iterations": 40, "resolution": 1000}}


def _artefact_bytes(store: Path) -> dict[str, bytes]:
    """Every artefact file except meta.json and timings.csv (wall times) and recordings."""
    files = {}
    for path in sorted(store.glob("*/[0-9a-f]*/*")):
        if path.name not in ("meta.json", "recording.rrd", "timings.csv"):
            files[path.relative_to(store).as_posix()] = path.read_bytes()
    return files


def test_dask_cluster_and_process_pool_give_the_serial_results_byte_for_byte(tmp_path):
    from distributed import LocalCluster

    # one object, two samples: the schedulers still run independent tasks side by side (the
    # suite must stay under 10 minutes on 2 cores; two objects doubled this test's 100 s)
    params = write_params(tmp_path, ["cup"], samples=2, extra=SMALL)
    serial, pool, dask = tmp_path / "serial", tmp_path / "pool", tmp_path / "dask"
    assert run_pipeline(params, serial, reports=tmp_path / "reports-serial") == 0
    import pipeline

    common = ["--params", str(params), "--no-progress"]
    assert pipeline.main([*common, "--store", str(pool), "--reports", str(tmp_path / "reports-pool"),
                          "--jobs", "2"]) == 0
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        assert pipeline.main([*common, "--store", str(dask), "--reports", str(tmp_path / "reports-dask"),
                              "--scheduler", cluster.scheduler_address]) == 0
    expected = _artefact_bytes(serial)
    # files per object: load 1, decompose 2; per sample: noise, reconstruct, remesh, scores 1 each, and
    # synthesize, verify and certify 1 each for both cages
    assert len([k for k in expected if not k.startswith("aggregate/")]) == 1 * (3 + 2 * (4 + 2 * 3))
    assert _artefact_bytes(pool) == expected
    assert _artefact_bytes(dask) == expected
    results = (tmp_path / "reports-serial" / "results.csv").read_bytes()
    assert (tmp_path / "reports-pool" / "results.csv").read_bytes() == results
    assert (tmp_path / "reports-dask" / "results.csv").read_bytes() == results


def test_two_pipelines_on_one_cache_compute_each_task_once(tmp_path):
    params = write_params(tmp_path, ["cup"], samples=3)
    store = tmp_path / "derived"
    cmd = [sys.executable, str(ROOT / "pipeline.py"), "--params", str(params), "--store", str(store),
           "--reports", str(tmp_path / "reports"), "--jobs", "1", "--no-progress", "--until", "remesh"]
    first = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    second = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    outputs = [proc.communicate(timeout=600) for proc in (first, second)]
    assert first.returncode == 0 and second.returncode == 0, outputs
    counts = [stage_counts(out) for out, _ in outputs]
    for stage, total in {"load": 1, "noise": 3, "reconstruct": 3, "remesh": 3}.items():
        computed = counts[0][stage][0] + counts[1][stage][0]
        assert computed == total, (stage, counts)
    artefacts = list(Store(store).iter_artefacts())
    assert len(artefacts) == 10
    assert all(Store(store).check(stage, key) is None for stage, key in artefacts)


def test_every_stage_forced_twice_gives_the_same_bytes_articulated_hands_included(tmp_path):
    """No artefact holds a timing, a host, a pid or a path: recomputing every stage gives
    every artefact file byte for byte (meta.json holds the timings; recordings carry
    Rerun's own timestamps)."""
    extra = dict(SMALL, hands={"S2": ["net", "schunk_sdh"], "S1": ["net", "two_finger"]})
    params = write_params(tmp_path, ["cup"], samples=1, extra=extra)
    store = tmp_path / "derived"
    assert run_pipeline(params, store, reports=tmp_path / "reports") == 0
    first = _artefact_bytes(store)
    grasps = [name for name in first if name.startswith("synthesize/") and name.endswith("grasp.json")]
    assert len(grasps) == 4  # net S2 and S1, SDH S2, 2-finger S1
    assert run_pipeline(params, store, "--force", reports=tmp_path / "reports") == 0
    assert _artefact_bytes(store) == first


def _unimportable_check():
    """A worker check from a module only this process has: a worker unpickling it fails
    with ModuleNotFoundError, as one without the project installed fails on ours."""
    import types

    module = types.ModuleType("geocage_absent_on_workers")
    exec("def check(root, token, expected):\n    return []\n", module.__dict__)
    sys.modules[module.__name__] = module
    return module.check


def test_dask_workers_get_an_absolute_store_and_refuse_other_code_or_no_store(tmp_path, monkeypatch, capsys):
    from distributed import Client, LocalCluster

    from geocage.workflow import cluster

    monkeypatch.chdir(tmp_path)
    params = write_params(tmp_path, ["cup"])
    import pipeline

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as local:
        common = ["--params", str(params), "--no-progress", "--scheduler", local.scheduler_address,
                  "--until", "noise"]
        # a relative --store is made absolute before the tasks are sent (the workers' cwd is elsewhere)
        assert pipeline.main([*common, "--store", "rel/derived", "--reports", "rel/reports"]) == 0
        assert stage_counts(capsys.readouterr().out) == {"load": (1, 0), "noise": (1, 0)}
        assert len(list((tmp_path / "rel" / "derived" / "noise").glob("[0-9a-f]*"))) == 1

        with Client(local.scheduler_address) as client:
            root = tmp_path / "rel" / "derived"
            assert cluster.check_workers(client, root, {"noise", "remesh"}) == []
            # a worker that does not see the marker the client wrote: another folder at that path
            token = cluster.write_marker(root)
            answers = client.run(cluster.worker_check, str(tmp_path / "elsewhere"), token,
                                 cluster.fingerprints({"noise"}))
            assert all("cannot read" in a[0] and "shared filesystem" in a[0] for a in answers.values())
            # a worker whose code differs: named by file
            expected = cluster.fingerprints({"remesh"})
            expected["remesh"]["sources"]["stages/remesh.py"] = "0" * 64
            expected["remesh"]["libraries"]["gpytoolbox"] = "0.0.1"
            answers = client.run(cluster.worker_check, str(root), token, expected)
            for problems in answers.values():
                assert "stages/remesh.py differs from the client's" in problems
                assert any(p.startswith("gpytoolbox ") and p.endswith("0.0.1 on the client") for p in problems)
            # a worker that cannot import what it is sent: one line naming its address
            lines = cluster.check_workers(client, root, {"noise"}, check=_unimportable_check())
            assert len(lines) == 2 and all(line.startswith("worker tcp://127.0.0.1:") and
                                           "cannot run the project's code" in line for line in lines)

        # and the pipeline refuses to start such a run, naming each worker
        monkeypatch.setattr(pipeline, "check_workers", lambda client, root, stages: cluster.check_workers(
            client, root, stages, check=_unimportable_check()))
        assert pipeline.main([*common, "--store", "rel/derived", "-P", "noise.sigma=0.02"]) == 2
        err = capsys.readouterr().err
        assert "cannot run this experiment" in err and err.count("worker tcp://") == 2


_CALLS: list[str] = []


def _count_call(name: str) -> int:
    _CALLS.append(name)
    return _CALLS.count(name)


def test_a_task_submitted_again_to_a_dask_cluster_runs_again(tmp_path):
    """run_graph submits a task again after a KilledWorker (to run it alone); a pure call of
    the same arguments would be handed the failed future still held, without running."""
    from distributed import LocalCluster

    import pipeline
    from geocage.workflow.cache import Store

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as local:
        client, executor = pipeline._dask_executor(local.scheduler_address, Store(tmp_path / "store"), {"noise"})
        try:
            name = str(tmp_path)  # a call of its own, also when the test runs again in this process
            first = executor.submit(_count_call, name)
            assert first.result(timeout=30) == 1
            again = executor.submit(_count_call, name)  # while ``first`` is still held
            assert again.result(timeout=30) == 2
        finally:
            client.close()
