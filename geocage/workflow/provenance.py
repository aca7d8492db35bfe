"""Where a run's reports came from: ``run.json`` (command, params, code, environment,
times, task counts), the equivalent of ``dvc.lock`` or a Snakemake run summary.

``run.json`` is written beside the tables by every run that publishes; it is the one
report file that holds times and this machine's facts, so the tables themselves stay
byte-identical between identical runs.
"""

from __future__ import annotations

import datetime
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

from geocage.digest import canonical_json, sha256_bytes
from geocage.workflow.cache import PROJECT_ROOT


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (or what platform knows)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def git_state(root: Path = PROJECT_ROOT) -> dict:
    """``{"commit": sha or None, "dirty": bool or None}`` of the checkout at ``root``
    (None where git or the repository is not there). Untracked files do not count."""
    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=20)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    changes = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit.strip() if commit else None,
            "dirty": None if changes is None else bool(changes.strip())}


def installed_versions() -> dict[str, str]:
    """Every installed distribution and its version, by lower-case name."""
    versions = {}
    for dist in importlib.metadata.distributions():
        name = (dist.metadata["Name"] or "").lower()
        if name:
            versions[name] = dist.version
    return dict(sorted(versions.items()))


def environment() -> dict:
    """The machine and the Python environment a run computed in."""
    return {
        "cpu": cpu_model(), "cores": os.cpu_count(), "machine": platform.machine(),
        "system": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(), "executable_prefix_is_venv": sys.prefix != sys.base_prefix,
        "libraries": installed_versions(),
    }


def now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def run_record(*, argv: list[str], params: dict, overrides: list[str], complete: bool, reasons: list[str],
               started: str, counts: dict[str, dict[str, int]], published: list[str]) -> dict:
    """The content of ``run.json``. ``params`` are the validated params after overrides;
    ``reasons`` say why a partial run is partial; ``counts`` is per stage the number of
    tasks computed, cached, failed and blocked."""
    return {
        "command": ["pipeline.py", *argv],
        "complete": complete, "partial_because": reasons,
        "params": params, "params_sha256": sha256_bytes(canonical_json(params).encode()),
        "overrides": overrides,
        "git": git_state(),
        "environment": environment(),
        "started": started, "finished": now(),
        "tasks": counts,
        "published": sorted(published),
    }


def write_json(path: Path, data: dict) -> None:
    """Write ``data`` as indented JSON, atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, path)
