"""Shared fixtures: small parameter files and a way to run the pipeline in-process."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

RAW = ROOT / "data" / "raw"
OBJECTS = {
    "dumbbells": {"path": str(RAW / "dumbbells.ply")},
    "pony": {"path": "pkg:pymeshlab/tests/sample_meshes/cow.obj"},
    "cup": {"path": str(RAW / "cup.ply")},
    "bunny": {"path": "pkg:pymeshlab/tests/sample_meshes/bunny.obj"},
}

# Small but real: a coarse Poisson and a 300-vertex remesh keep one task under a second or two.
FAST = {
    "noise": {"sigma": 0.01, "min_points": 4000},
    "reconstruct": {"depth": 6},
    "remesh": {"target_vertices": 300, "tolerance": 0.05, "iterations": 10, "predecimate_faces": 6000},
}


def write_params(folder: Path, objects: list[str], *, samples: int = 1, scales=(1,), extra: dict | None = None,
                 fast: bool = True, object_specs: dict | None = None) -> Path:
    """Write a params.yaml for ``objects`` into ``folder`` and return its path."""
    specs = dict(OBJECTS, **(object_specs or {}))
    data = {
        "experiment": {"name": "test", "objects": objects, "scales": list(scales), "samples": samples, "seed": 7},
        "objects": {name: specs[name] for name in objects},
    }
    if fast:
        for section, values in FAST.items():
            data[section] = dict(values)
    for section, values in (extra or {}).items():
        data.setdefault(section, {}).update(values)
    path = folder / "params.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def run_pipeline(params: Path, store: Path, *args: str, reports: Path | None = None) -> int:
    """``python pipeline.py`` in this process, serial, no progress bar; returns the exit code."""
    import pipeline

    reports = reports or store.parent / "reports"
    return pipeline.main(["--params", str(params), "--store", str(store), "--reports", str(reports),
                          "--jobs", "1", "--no-progress", *args])


def stage_counts(output: str) -> dict[str, tuple[int, int]]:
    """Parse the closing 'STAGE: N computed, M cached' lines."""
    counts = {}
    for line in output.splitlines():
        head, sep, rest = line.partition(": ")
        if sep and " computed, " in rest and " " not in head:
            parts = rest.split(", ")
            counts[head] = (int(parts[0].split()[0]), int(parts[1].split()[0]))
    return counts


@pytest.fixture
def workdir(tmp_path: Path) -> Path:
    return tmp_path


def assert_timelines_equal(first: dict, second: dict) -> None:
    """Two verify_grasp timelines are identical, their hand samples included."""
    import numpy as np

    assert first.keys() == second.keys()
    for key, value in first.items():
        if isinstance(value, dict):
            assert_timelines_equal(value, second[key])
        elif isinstance(value, np.ndarray):
            assert np.array_equal(value, second[key], equal_nan=True), key
        else:
            assert value == second[key], key
