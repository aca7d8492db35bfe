"""Rerun recordings: one ``recording.rrd`` per task, merged per object after a run.

Every task of one object logs with application id ``geocage`` and recording id
``<object>``, derived from the task, never from a clock, so the recordings of an
object open together in one viewer whether a task ran now or came from the cache.
Log time and log tick are switched off, and entities are placed under
``<stage>/<task label>/...`` so that the merged recording is one tree.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import rerun as rr

APPLICATION_ID = "geocage"
MERGE_TIMEOUT_S = 300  # `rerun rrd route` has been seen to stall on a merge of ~300 MB


def open_recording(path: Path, recording_id: str) -> rr.RecordingStream:
    """A recording stream that writes to ``path`` with deterministic ids."""
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id, send_properties=False)
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    rec.save(str(path))
    return rec


def close_recording(rec: rr.RecordingStream) -> None:
    rec.flush()
    rec.disconnect()


def log_mesh(rec: rr.RecordingStream, entity: str, vertices: np.ndarray, faces: np.ndarray,
             colors: np.ndarray | None = None, color=(180, 180, 200)) -> None:
    """Log a triangle mesh; ``colors`` is (n, 3) uint8 per vertex, else one colour."""
    kwargs = {}
    if colors is not None:
        kwargs["vertex_colors"] = np.asarray(colors, dtype=np.uint8)
    else:
        kwargs["albedo_factor"] = [c / 255 for c in color] + [1.0]
    rec.log(entity, rr.Mesh3D(vertex_positions=np.asarray(vertices, dtype=np.float32),
                              triangle_indices=np.asarray(faces, dtype=np.uint32), **kwargs))


def log_points(rec: rr.RecordingStream, entity: str, points: np.ndarray, radius: float = 0.004,
               color=(230, 120, 40)) -> None:
    rec.log(entity, rr.Points3D(np.asarray(points, dtype=np.float32), radii=radius, colors=[color]))


def log_text(rec: rr.RecordingStream, entity: str, text: str) -> None:
    rec.log(entity, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN))


def scalar_colors(values: np.ndarray) -> np.ndarray:
    """Map values to a blue-white-red ramp, (n, 3) uint8 (min blue, max red)."""
    values = np.asarray(values, dtype=np.float64)
    span = np.ptp(values) if values.size else 0.0
    t = (values - values.min()) / span if span > 0 else np.full(values.shape, 0.5)
    blue, white, red = np.array([40, 80, 220]), np.array([240, 240, 240]), np.array([220, 40, 40])
    low = blue + (white - blue) * (2 * t[:, None]).clip(0, 1)
    high = white + (red - white) * (2 * t[:, None] - 1).clip(0, 1)
    return np.where(t[:, None] < 0.5, low, high).astype(np.uint8)


def rerun_cli() -> str:
    """Path of the ``rerun`` command-line tool installed with the SDK."""
    candidate = Path(sys.executable).with_name("rerun")
    if candidate.exists():
        return str(candidate)
    found = shutil.which("rerun")
    if not found:
        raise RuntimeError("the rerun command-line tool (from rerun-sdk) is not on PATH")
    return found


def merge_recordings(paths: list[Path], output: Path, recording_id: str) -> None:
    """Merge task recordings into one ``.rrd`` with one application and recording id."""
    output.parent.mkdir(parents=True, exist_ok=True)
    tmp = output.with_name(f".{output.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")  # unique per writer
    cmd = [rerun_cli(), "rrd", "route", "--application-id", APPLICATION_ID,
           "--recording-id", recording_id, "-o", str(tmp), *map(str, paths)]
    try:
        result = subprocess.run(cmd, capture_output=True, text=True, timeout=MERGE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        tmp.unlink(missing_ok=True)
        raise RuntimeError(f"merging {len(paths)} recordings into {output} took more than {MERGE_TIMEOUT_S} s; "
                           "skipped (the task recordings are intact in data/derived)") from None
    if result.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise RuntimeError(f"merging recordings into {output} failed: {result.stderr.strip()[-400:]}")
    os.replace(tmp, output)


def recording_entities(path: Path) -> set[str]:
    """Entity paths stored in an ``.rrd`` file (read back with ``rerun rrd print``)."""
    result = subprocess.run([rerun_cli(), "rrd", "print", str(path)], capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"rerun rrd print {path} failed: {result.stderr.strip()[-400:]}")
    entities = set()
    for line in result.stdout.splitlines():
        if line.startswith("Chunk(") and " - /" in line:
            entities.add(line.split(" - ", 1)[1].split(" - ", 1)[0].strip())
    return entities
