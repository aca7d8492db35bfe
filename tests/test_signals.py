"""Stopping a parallel run: SIGTERM stops its workers; a killed pipeline leaves no worker behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import ROOT, write_params

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def alive(pid: int) -> bool:
    """True while the process exists and is not a zombie."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def start_busy_run(tmp_path: Path) -> tuple[subprocess.Popen, list[int]]:
    """A --jobs 2 run whose two workers are both inside a (slowed) reconstruct task;
    returns the pipeline process and the workers' pids."""
    params = write_params(tmp_path, ["cup"], samples=3)
    store = tmp_path / "derived"
    cmd = [sys.executable, str(ROOT / "pipeline.py"), "--params", str(params), "--store", str(store),
           "--reports", str(tmp_path / "reports"), "--jobs", "2", "--no-progress", "--until", "remesh"]
    env = dict(os.environ, GEOCAGE_TEST_DELAY="reconstruct=120")
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    work = []
    while time.time() < deadline:
        work = list((store / "reconstruct" / ".tmp").glob("*/recording.rrd"))
        if len(work) >= 2:
            break
        time.sleep(0.1)
    assert len(work) >= 2, "the two workers never started their reconstruct tasks"
    pids = sorted({int(path.parent.name.split(".")[1]) for path in work})  # folders are KEY.PID.RANDOM
    assert len(pids) == 2 and all(alive(pid) for pid in pids)
    return proc, pids


def wait_gone(pids: list[int], seconds: float) -> list[int]:
    deadline = time.time() + seconds
    while time.time() < deadline and any(alive(pid) for pid in pids):
        time.sleep(0.1)
    return [pid for pid in pids if alive(pid)]


def test_sigterm_stops_the_workers_keeps_finished_work_and_exits_143(tmp_path):
    proc, workers = start_busy_run(tmp_path)
    started = time.time()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143, err
    assert time.time() - started < 15
    assert "terminated (SIGTERM)" in err and "Traceback" not in err
    assert wait_gone(workers, 5.0) == []
    store = tmp_path / "derived"
    assert list((store / "noise").glob("[0-9a-f]*/meta.json"))  # finished artefacts are kept
    assert not list((store / "reconstruct").glob("[0-9a-f]*"))  # the stopped tasks left none
    assert not list((store / "reconstruct" / ".tmp").glob("*"))  # nor their work folders


def test_workers_of_a_killed_pipeline_exit_within_seconds(tmp_path):
    proc, workers = start_busy_run(tmp_path)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    assert wait_gone(workers, 5.0) == []
