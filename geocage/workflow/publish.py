"""Publishing a run: the aggregate's tables and plots copied to ``reports/``, and every
object's task recordings merged into one ``.rrd`` per object with its blueprint."""

from __future__ import annotations

import concurrent.futures as cf
import os
import shutil
import subprocess
import threading
import uuid
from pathlib import Path

from geocage.digest import canonical_json
from geocage.reporting import blueprint, recording
from geocage.reporting.centres import task_entity
from geocage.workflow.cache import PROJECT_ROOT, Store, Task
from geocage.workflow.view import grasp_record

REPORT_FILES = ("results.csv", "timings.csv", "table1.csv", "table1.tex", "table1.txt", "table1.png",
                "table1_vs_paper.md", "success_by_scale.png", "paper_comparison.png", "certificate.md",
                "certificate.png", "replicates.csv", "replicates.md")


def publish_reports(tasks: list[Task], store: Store, reports: Path) -> list[Path]:
    """Copy the aggregate's tables and plots into ``reports/`` (atomically, file by file)."""
    written = []
    for task in tasks:
        if task.stage != "aggregate" or store.check(task.stage, task.key) is not None:
            continue
        reports.mkdir(parents=True, exist_ok=True)
        for name in REPORT_FILES:
            source = store.path(task.stage, task.key) / name
            if source.is_file():
                tmp = reports / f".{name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp"
                shutil.copyfile(source, tmp)
                os.replace(tmp, reports / name)
                written.append(reports / name)
            else:  # not made this time (a plot that failed): no stale copy from an earlier run
                (reports / name).unlink(missing_ok=True)
    return written


def _reuse_merged(target: Path, listing: str, folders) -> Path | None:
    """A merged file of an earlier run with exactly ``listing`` as its sources, put at
    ``target`` (a hard link, or a copy across file systems); None if there is none."""
    for folder in folders:
        candidate, sources = Path(folder) / target.name, Path(folder) / f".{target.name}.sources"
        try:
            if Path(folder).resolve() == target.parent.resolve() or sources.read_text() != listing:
                continue
        except OSError:  # no such folder or listing
            continue
        tmp = target.with_name(f".{target.name}.{os.getpid()}.{threading.get_ident()}.tmp")
        tmp.unlink(missing_ok=True)
        try:
            try:
                os.link(candidate, tmp)
            except OSError:
                shutil.copyfile(candidate, tmp)
        except OSError:
            tmp.unlink(missing_ok=True)
            continue
        os.replace(tmp, target)
        return candidate
    return None


def merge_object_recordings(tasks: list[Task], store: Store, out_dir: Path, experiment: str,
                            log=lambda message: None, jobs: int = 1, reuse=(), ups: dict | None = None) -> list[Path]:
    """One ``<object>.rrd`` under ``out_dir`` holding every present task recording of that object,
    and ``aggregate.rrd`` with the run's tables and plots; ``jobs`` merges at a time (each
    is a ``rerun rrd route`` process). A merged file that ``out_dir`` already has from the
    same task recordings is kept, and one in a folder of ``reuse`` (earlier runs' recording
    folders) is linked instead of merging again. ``ups``: object -> its up axis (``+y``, ...),
    which the layout's 3-D views keep up (default ``+z``)."""
    ups = ups or {}
    by_object: dict[str, list[Path]] = {}
    entities: dict[str, list[str]] = {}  # the task entities of each object (aggregate: none, no layout)
    seen: set[str] = set()
    for task in tasks:
        rrd = store.path(task.stage, task.key) / "recording.rrd"
        entity = task_entity(task.stage, task.label)
        if entity in seen and task.context.get("tags"):
            # synthesize.rankings with both scored rankings: their best centres' tasks keep Table I's
            # labels (and keys, and entities); the first listed is merged, the other stays in the store
            continue
        seen.add(entity)
        if rrd.is_file():
            by_object.setdefault(task.label.get("object", task.stage), []).append(rrd)
            if "object" in task.label:
                entities.setdefault(task.label["object"], []).append(entity)

    def merge(obj: str, paths: list[Path]) -> Path | None:
        target = out_dir / f"{obj}.rrd"
        # the merged file is remade only when the set of task recordings changed
        sources = target.with_name(f".{obj}.rrd.sources")
        listing = canonical_json([experiment, "recording id", obj, "layout 5"]
                                 + [str(p.parent.relative_to(store.root)) for p in paths])
        if target.is_file() and sources.is_file() and sources.read_text() == listing:
            return target
        out_dir.mkdir(parents=True, exist_ok=True)
        reused = _reuse_merged(target, listing, reuse) is not None  # it has its layout already
        if reused:
            log(f"{obj}: the same {len(paths)} recordings as an earlier run's merged file, reused")
        else:
            log(f"merging {len(paths)} recordings of {obj}")
            try:
                recording.merge_recordings(paths, target, recording_id=obj)  # geocage.reporting.entities: one rule
            except (RuntimeError, OSError) as exc:  # no rerun tool, a stalled merge: the tables still get published
                log(f"warning: the recordings of {obj} were not merged: {exc}")
                return None
        if obj in entities and not reused:
            try:
                record = grasp_record(tasks, store, blueprint.default_grasp(entities[obj]) or "", obj)
                layout = blueprint.object_blueprint(entities[obj], up=ups.get(obj, "+z"), grasp_record=record)
                blueprint.attach_blueprint(target, layout, recording.APPLICATION_ID)
            except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
                log(f"warning: {target.name} has no layout: {exc}")
        tmp = sources.with_name(f"{sources.name}.{os.getpid()}.{threading.get_ident()}.tmp")
        tmp.write_text(listing)
        os.replace(tmp, sources)
        return target

    with cf.ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        merged = list(pool.map(lambda item: merge(*item), by_object.items()))
    return [path for path in merged if path is not None]


def relative(path: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(PROJECT_ROOT))
    except ValueError:
        return str(path)
