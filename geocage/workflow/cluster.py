"""Running on a Dask cluster safely: every worker must see the client's store and run
the client's code.

Before a ``--scheduler`` run sends a task, :func:`check_workers` asks each worker
(``Client.run``) to import the project, to find the marker file the client wrote into
the store (so a worker on another machine without the shared filesystem, or with the
store at another path, is caught before it computes into a folder no one reads), and to
hash its stage sources and library versions the way the cache keys do. Every task
carries its stage's part of that fingerprint (:func:`fingerprints`), and a worker that
joins later and differs fails that task with a message naming the stage (see
:func:`geocage.workflow.execute.execute`).
"""

from __future__ import annotations

import os
import socket
import uuid
from pathlib import Path

from geocage.workflow.cache import stage_identity

MARKER = ".geocage-store"


def write_marker(root: Path) -> str:
    """Write a fresh token into ``root/.geocage-store`` and return it."""
    root.mkdir(parents=True, exist_ok=True)
    token = uuid.uuid4().hex
    tmp = root / f"{MARKER}.{os.getpid()}.tmp"
    tmp.write_text(token + "\n")
    os.replace(tmp, root / MARKER)
    return token


def fingerprints(stages: set[str]) -> dict[str, dict]:
    """``{stage: {"sources": {file: sha256}, "libraries": {lib: version}}}``."""
    return {stage: stage_identity(stage) for stage in sorted(stages)}


def differences(expected: dict[str, dict]) -> list[str]:
    """How this process's code and libraries differ from ``expected`` (from
    :func:`fingerprints` on the client): one line per file or library."""
    problems = []
    for stage, want in sorted(expected.items()):
        have = stage_identity(stage)
        for path in sorted(set(want["sources"]) | set(have["sources"])):
            if want["sources"].get(path) != have["sources"].get(path):
                problems.append(f"{path} differs from the client's")
        for lib in sorted(set(want["libraries"]) | set(have["libraries"])):
            a, b = want["libraries"].get(lib), have["libraries"].get(lib)
            if a != b:
                problems.append(f"{lib} {b} here, {a} on the client")
    return sorted(set(problems))


def worker_check(root: str, token: str, expected: dict[str, dict]) -> list[str]:
    """Run on each worker: what keeps this worker from computing the client's tasks."""
    problems = []
    marker = Path(root) / MARKER
    try:
        seen = marker.read_text().strip()
    except OSError:
        problems.append(f"cannot read {marker}: the store is not at this path on {socket.gethostname()} "
                        "(a shared filesystem, mounted at the same path, is needed)")
    else:
        if seen != token:
            problems.append(f"{marker} holds another run's token: this worker sees a different folder at {root}")
    problems += differences(expected)
    return problems


def check_workers(client, root: Path, stages: set[str], check=worker_check) -> list[str]:
    """One line per worker that cannot take this run's tasks (empty when all can); also
    when there is no worker at all."""
    token = write_marker(root)
    expected = fingerprints(stages)
    try:
        answers = client.run(check, str(root), token, expected, on_error="return")
    except Exception as exc:  # noqa: BLE001 - a scheduler refusing the call
        return [f"the workers could not be asked: {type(exc).__name__}: {exc}"]
    if not answers:
        return ["the scheduler has no workers"]
    lines = []
    for address, answer in sorted(answers.items()):
        if isinstance(answer, BaseException):
            lines.append(f"worker {address} cannot run the project's code (is geocage installed there, "
                         f"from the same checkout?): {type(answer).__name__}: {answer}")
        else:
            lines += [f"worker {address}: {problem}" for problem in answer]
    return lines

