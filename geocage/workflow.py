"""The task graph of the experiment and the scheduler that runs it.

``build_graph`` turns validated params into tasks (see ../shared/DESIGN.md):

    load(o) -> noise(o, k) -> reconstruct(o, k) -> remesh(o, k) -> scores(o, k, s)

The K noisy meshes of an object are made once and reused for every scale.
``run_graph`` computes what is not cached, in dependency order, in this process or
a pool of worker processes; a failed task blocks only the tasks that need its output.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import hashlib
import heapq
import importlib
import multiprocessing
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from . import recording, scheduling, viewer
from .entities import entity_path, recording_id
from .cache import PROJECT_ROOT, Store, Task, canonical_json, library_version, sha256_file, stage_libraries, \
    stage_sources
from .params import Params, resolve_mesh_path

STAGES = ["load", "noise", "reconstruct", "remesh", "decompose", "scores", "synthesize", "verify", "certify",
          "aggregate"]
PAPER_TABLE = PROJECT_ROOT / "data" / "paper" / "table1.csv"
REPORT_FILES = ("results.csv", "timings.csv", "table1.csv", "table1.tex", "table1.txt", "table1.png",
                "table1_vs_paper.md", "success_by_scale.png", "paper_comparison.png", "certificate.md",
                "certificate.png")
LIBRARIES_RECORDED = ("numpy", "scipy", "trimesh", "open3d", "pymeshlab", "gpytoolbox",
                      "potpourri3d", "coacd", "pybullet", "rerun-sdk")
TEST_DELAY_ENV = "GEOCAGE_TEST_DELAY"  # "stage=seconds": tests only, to kill a task mid-write


class StageError(RuntimeError):
    """A stage met input it cannot work with; the message says which and why."""


@dataclass
class StageContext:
    """What a stage runner sees: its parameters, input folders, an output folder, a recording."""

    stage: str
    label: dict
    params: dict
    context: dict
    inputs: dict[str, Path]
    out: Path
    rec: object
    warnings: list[str] = field(default_factory=list)

    @property
    def entity(self) -> str:
        """Entity path of this task in the object's recording: ``stage/k03/s4/...``."""
        return entity_path(self.stage, self.label)

    def warn(self, message: str) -> None:
        self.warnings.append(message)


def derive_seed(*parts) -> int:
    """A 32-bit seed from the master seed and a task's identity (never from time or order)."""
    return int(hashlib.sha256(canonical_json(list(parts)).encode()).hexdigest()[:8], 16)


def _hand_digests(params: Params) -> dict[str, str]:
    """Load every articulated hand the experiment names (so a bad hand file fails before any
    work, naming the file and the key) and return what its grasps' cache keys hold of it."""
    from geocage.hands import hand_digest, load_hand

    specs, digests = {}, {}
    for cage in ("S2", "S1"):
        for hand in getattr(params.hands, cage):
            if hand == "net":
                continue
            if hand not in specs:  # a hand of both cages is loaded and hashed once
                specs[hand], digests[hand] = load_hand(hand), hand_digest(hand)
            if cage not in specs[hand].cages:
                raise ValueError(f"hands.{cage}: hand {hand!r} ({specs[hand].path}) serves cages "
                                 f"{list(specs[hand].cages)} only")
    return digests


def build_graph(params: Params, base: Path) -> list[Task]:
    """All tasks of the experiment, inputs before the tasks that read them."""
    exp = params.experiment
    tasks: list[Task] = []
    hand_keys = _hand_digests(params)
    for obj in exp.objects:
        spec = params.objects[obj]
        mesh_file = resolve_mesh_path(spec.path, base)
        load = Task("load", {"object": obj},
                    {**params.load.model_dump(), "normalize": spec.normalize, "rotate": list(spec.rotate),
                     "file_sha256": sha256_file(mesh_file)},
                    context={"path": str(mesh_file)})
        decompose = Task("decompose", {"object": obj}, params.decompose.model_dump(), {"original": load})
        tasks += [load, decompose]
        for k in range(1, exp.samples + 1):
            noise = Task("noise", {"object": obj, "sample": k},
                         {**params.noise.model_dump(), "seed": derive_seed(exp.seed, obj, k)},
                         {"original": load})
            recon = Task("reconstruct", {"object": obj, "sample": k}, params.reconstruct.model_dump(),
                         {"points": noise})
            remesh = Task("remesh", {"object": obj, "sample": k}, params.remesh.model_dump(),
                          {"mesh": recon})
            tasks += [noise, recon, remesh]
            for s in exp.scales_for(obj):
                scores = Task("scores", {"object": obj, "sample": k, "scale": s},
                              {**params.scores.model_dump(), "scale": s}, {"mesh": remesh})
                tasks.append(scores)
                for cage in ("S2", "S1"):
                    for hand in getattr(params.hands, cage):
                        label = {"object": obj, "sample": k, "scale": s, "hand": hand, "cage": cage}
                        synth = Task("synthesize", label,
                                     {**params.synthesize.model_dump(), **params.simulation.model_dump(),
                                      **({"hand_sha256": hand_keys[hand]} if hand in hand_keys else {})},
                                     {"scores": scores, "mesh": remesh, "original": load, "parts": decompose})
                        verify = Task("verify", label,
                                      {**params.verify.model_dump(),
                                       "seed": derive_seed(exp.seed, "verify", obj, k, s, hand, cage)},
                                      {"grasp": synth, "parts": decompose})
                        certify = Task("certify", label,
                                       {**params.certify.model_dump(),
                                        "seed": derive_seed(exp.seed, "certify", obj, k, s, hand, cage)},
                                       {"grasp": synth, "parts": decompose})
                        tasks += [synth, verify, certify]
    results = {task.name: task for task in tasks if task.stage in ("scores", "verify", "certify")}
    tasks.append(Task("aggregate", {}, {**params.aggregate.model_dump(), "objects": list(exp.objects),
                                        "samples": exp.samples, "sigma": params.noise.sigma,  # for the caption
                                        "paper_table_sha256": sha256_file(PAPER_TABLE),
                                        "certify_budget": params.certify.max_checks},
                      results, context={"paper_table": str(PAPER_TABLE)}))
    return tasks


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


def execute(spec: dict, force: bool = False) -> dict:
    """Compute one task in this process and commit its artefact atomically.

    Holds the task's lock throughout, so a second process waiting for the same key
    finds the finished artefact instead of computing it again."""
    store = Store(spec["root"])
    stage, key = spec["stage"], spec["key"]
    if "fingerprint" in spec:
        from .cluster import differences

        found = differences({stage: spec["fingerprint"]})
        if found:
            raise StageError(f"{socket.gethostname()} runs other code or libraries for {stage} than the "
                             f"pipeline that sent the task: {'; '.join(found)}")
    with store.lock(stage, key):
        if not force and store.check(stage, key) is None:
            return {"status": "cached"}
        work = store.new_workdir(stage, key)
        try:
            module = importlib.import_module(f"stages.{stage}")
            rec = recording.open_recording(work / "recording.rrd", recording_id(spec["label"], stage))
            ctx = StageContext(stage, spec["label"], spec["params"], spec.get("context", {}),
                               {n: store.path(i["stage"], i["key"]) for n, i in spec["inputs"].items()},
                               work, rec)
            start = time.perf_counter()
            try:
                summary = module.run(ctx) or {}
            finally:
                recording.close_recording(rec)
            wall = time.perf_counter() - start
            _test_delay(stage)
            meta = {
                "stage": stage, "label": spec["label"], "params": spec["params"],
                "inputs": {n: i["key"] for n, i in spec["inputs"].items()},
                "code": stage_sources(stage),
                "libraries": {lib: library_version(lib) for lib in LIBRARIES_RECORDED},
                "python": sys.version.split()[0], "wall_time": wall,
                "warnings": ctx.warnings, "summary": summary,
            }
            store.commit(stage, key, work, meta)
            store.write_index(stage, spec["label"], {
                "key": key, "code": stage_sources(stage), "libraries": stage_libraries(stage),
                "params": spec["params"],
                "inputs": {n: {"key": i["key"], "task": i.get("name", "")} for n, i in spec["inputs"].items()}})
        except BaseException:
            shutil.rmtree(work, ignore_errors=True)
            raise
    return {"status": "computed", "wall_time": wall, "warnings": ctx.warnings}


def _test_delay(stage: str) -> None:
    value = os.environ.get(TEST_DELAY_ENV, "")
    name, _, seconds = value.partition("=")
    if name == stage and seconds:
        time.sleep(float(seconds))


def _execute_safely(spec: dict, force: bool) -> dict:
    """Worker entry point: turn any exception into a message the parent can print."""
    try:
        return execute(spec, force)
    except Exception as exc:  # the message for the report; the traceback for --debug
        return {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                "traceback": "".join(traceback.format_exception(exc)).rstrip()}


class _InlineExecutor(cf.Executor):
    """Runs each submitted call at once in this process."""

    def submit(self, fn, /, *args, **kwargs):
        future: cf.Future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller through the future
            future.set_exception(exc)
        return future


@dataclass
class RunReport:
    computed: dict[str, int] = field(default_factory=dict)
    cached: dict[str, int] = field(default_factory=dict)
    failed: list[tuple[str, str]] = field(default_factory=list)
    blocked: list[tuple[str, str]] = field(default_factory=list)
    warnings: list[tuple[str, str]] = field(default_factory=list)
    damaged: list[tuple[str, str]] = field(default_factory=list)
    tracebacks: dict[str, str] = field(default_factory=dict)  # task name -> traceback of its failure

    def count(self, table: dict, stage: str) -> None:
        table[stage] = table.get(stage, 0) + 1

    @property
    def ok(self) -> bool:
        return not self.failed and not self.blocked

    def stage_counts(self, stage: str) -> dict[str, int]:
        """Tasks of ``stage`` computed, cached, failed and blocked in this run."""
        def of_stage(entries):
            return sum(name == stage or name.startswith(stage + "[") for name, _ in entries)

        return {"computed": self.computed.get(stage, 0), "cached": self.cached.get(stage, 0),
                "failed": of_stage(self.failed), "blocked": of_stage(self.blocked)}


LABEL_KEYS = ("object", "sample", "scale", "hand", "cage")


def parse_where(text: str) -> dict[str, set[str]]:
    """``"hand=schunk_sdh,scale=4|8"`` -> ``{"hand": {"schunk_sdh"}, "scale": {"4", "8"}}``;
    ``|`` separates alternatives. Raises ValueError naming the bad part."""
    where: dict[str, set[str]] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, sep, values = part.partition("=")
        name = name.strip()
        if not sep or not name or not values.strip():
            raise ValueError(f"--where {text!r}: expected LABEL=VALUE[|VALUE...], got {part!r}")
        if name not in LABEL_KEYS:
            raise ValueError(f"--where {text!r}: unknown label {name!r} (labels: {', '.join(LABEL_KEYS)})")
        where.setdefault(name, set()).update(v.strip() for v in values.split("|") if v.strip())
    if not where:
        raise ValueError(f"--where {text!r}: no LABEL=VALUE given")
    return where


def label_text(value) -> str:
    """A label value as task names print it: scale 4.0 -> "4", sample 3 -> "3"."""
    return f"{value:g}" if isinstance(value, float) else str(value)


def select(tasks: list[Task], until: str | None = None, only: str | None = None,
           where: dict[str, set[str]] | None = None) -> list[Task]:
    """The tasks of a run, in graph order: ``only`` STAGE's tasks; ``until`` STAGE's tasks
    and exactly the tasks they need (their inputs, transitively), as ``dvc repro STAGE``
    or a Snakemake target does (``--until scores`` runs no convex decomposition).

    ``where`` (from :func:`parse_where`) keeps, among those, the tasks whose label has
    every named key with one of the given values, and (except with ``only``) the tasks
    they need: ``--until verify --where hand=schunk_sdh`` runs the SDH's verify and
    synthesize tasks and the scores, meshes and parts they read. A value that no task
    has is an error (ValueError) naming the values there are."""
    if only:
        chosen = [t for t in tasks if t.stage == only]
    elif until:
        chosen = [t for t in tasks if t.stage == until]
    else:
        chosen = list(tasks)
    if where:
        for name, values in where.items():
            have = {label_text(t.label[name]) for t in chosen if name in t.label}
            unknown = sorted(values - have)
            if unknown:
                raise ValueError(f"--where {name}={'|'.join(sorted(values))}: no task has {name} "
                                 f"{', '.join(unknown)} (there are: {', '.join(sorted(have)) or 'none'})")
        chosen = [t for t in chosen
                  if all(name in t.label and label_text(t.label[name]) in values for name, values in where.items())]
    if only:
        return chosen
    if not until and not where:
        return chosen
    needed: set[str] = set()
    stack = list(chosen)
    while stack:
        task = stack.pop()
        if task.key not in needed:
            needed.add(task.key)
            stack.extend(task.inputs.values())
    return [t for t in tasks if t.key in needed]


def plan(tasks: list[Task], store: Store, force_stages: set[str] | None, report: RunReport) -> list[Task]:
    """The tasks that need computing (missing, damaged or forced), in graph order."""
    todo = []
    for task in tasks:
        forced = force_stages is not None and (not force_stages or task.stage in force_stages)
        problem = store.check(task.stage, task.key)
        if problem not in (None, "missing"):
            report.damaged.append((task.name, problem))
        if forced or problem is not None:
            todo.append(task)
    return todo


def uncached_inputs(task: Task, known: set[str], store: Store) -> list[str]:
    """Names of the task's inputs that are neither in ``known`` (keys cached or to be
    computed in this run) nor whole in the store."""
    return [d.name for d in task.inputs.values() if d.key not in known and store.check(d.stage, d.key) is not None]


def run_graph(tasks: list[Task], store: Store, *, force_stages: set[str] | None = None, jobs: int | None = 1,
              executor: cf.Executor | None = None, progress: bool = True, log=print) -> RunReport:
    """Compute every task of ``tasks`` that is not cached; return counts and failures.

    Ready tasks start in the order of their bottom level (geocage.scheduling: long
    chains first); with this function's own pool at most ``jobs`` run at a time, so
    the choice is made when a worker is free. ``jobs=None`` picks the number of workers
    (:func:`geocage.scheduling.auto_jobs`: one when the work is too small for a pool)."""
    report = RunReport()
    todo = plan(tasks, store, force_stages, report)
    for name, problem in report.damaged:
        log(f"warning: damaged artefact for {name}: {problem}; recomputing it")
    todo_keys = {t.key for t in todo}
    for task in tasks:
        if task.key not in todo_keys:
            report.count(report.cached, task.stage)
    forced = {t.key for t in todo if force_stages is not None and (not force_stages or t.stage in force_stages)}
    if jobs is None:
        jobs = scheduling.auto_jobs(todo, os.cpu_count() or 1)
    priority = scheduling.bottom_levels(todo)
    order = {t.key: index for index, t in enumerate(todo)}
    # dependants inside todo, and how many of its inputs each task still waits for
    children: dict[str, list[Task]] = {t.key: [] for t in todo}
    waits: dict[str, int] = {}
    for task in todo:
        deps = {dep.key for dep in task.inputs.values() if dep.key in todo_keys}
        waits[task.key] = len(deps)
        for dep in deps:
            children[dep].append(task)
    ready = [(-priority[t.key], order[t.key], t) for t in todo if waits[t.key] == 0]
    heapq.heapify(ready)
    failed_keys: set[str] = set()
    # artefacts known whole: verified by plan() or committed in this run; only other
    # inputs (those of --only, outside the selection) need checking before a task starts
    whole = {t.key for t in tasks if t.key not in todo_keys}
    running: dict[cf.Future, Task] = {}
    own_executor = executor is None
    if executor is None:
        # spawn, not fork: the parent has rerun's threads running, and fork copies locks held by them
        executor = _InlineExecutor() if jobs <= 1 else cf.ProcessPoolExecutor(
            max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_started, initargs=(os.getpid(),))
    limit = max(jobs, 1) if own_executor else len(todo) + 1  # a Dask cluster schedules by itself
    bar = _progress_bar(len(todo), progress)

    def block(task: Task, reason: str) -> None:
        """Mark ``task`` and, transitively, everything that reads it as not run."""
        stack = [(task, reason)]
        while stack:
            current, why = stack.pop()
            if current.key in failed_keys:
                continue
            failed_keys.add(current.key)
            report.blocked.append((current.name, why))
            bar.update(1)
            stack.extend((child, "an input task failed") for child in children[current.key])

    def release(task: Task) -> None:
        for child in children[task.key]:
            waits[child.key] -= 1
            if waits[child.key] == 0 and child.key not in failed_keys:
                heapq.heappush(ready, (-priority[child.key], order[child.key], child))

    try:
        while ready or running:
            while ready and len(running) < limit:
                _, _, task = heapq.heappop(ready)
                if task.key in failed_keys:
                    continue
                missing = uncached_inputs(task, whole, store)
                if missing:
                    block(task, f"needs {', '.join(missing)}, not cached")
                    continue
                running[executor.submit(_execute_safely, task.spec(store.root), task.key in forced)] = task
            if not running:
                continue
            done, _ = cf.wait(list(running), return_when=cf.FIRST_COMPLETED)
            for future in sorted(done, key=lambda f: order[running[f].key]):
                task = running.pop(future)
                result = future.result()
                bar.update(1)
                bar.set_postfix_str(task.name, refresh=False)
                if result["status"] == "failed":
                    report.failed.append((task.name, result["error"]))
                    report.tracebacks[task.name] = result.get("traceback", "")
                    log(f"error: {task.name}: {result['error']}")
                    failed_keys.add(task.key)
                    for child in children[task.key]:
                        block(child, "an input task failed")
                    continue
                whole.add(task.key)
                report.count(report.computed if result["status"] == "computed" else report.cached, task.stage)
                for message in result.get("warnings", []):
                    report.warnings.append((task.name, message))
                    log(f"warning: {task.name}: {message}")
                release(task)
    except KeyboardInterrupt:  # Ctrl-C, or SIGTERM through pipeline.py's handler (Terminated)
        for future in running:
            future.cancel()
        if own_executor and isinstance(executor, cf.ProcessPoolExecutor):
            _stop_workers(executor, store, list(running.values()))
        raise
    finally:
        bar.close()
        if own_executor:
            executor.shutdown(wait=True, cancel_futures=True)
    return report


class Terminated(KeyboardInterrupt):
    """The run was asked to stop (SIGTERM)."""


def _stop_workers(executor: cf.ProcessPoolExecutor, store: Store, running: list[Task]) -> None:
    """Terminate the pool's workers now (their tasks are lost, finished artefacts are
    kept) and remove the work folders they left."""
    workers = list(getattr(executor, "_processes", {}).values())
    for process in workers:
        with contextlib.suppress(OSError, ValueError):
            process.terminate()
    for process in workers:
        with contextlib.suppress(OSError, ValueError, AssertionError):
            process.join(5.0)
    pids = {str(process.pid) for process in workers}
    for task in running:
        for work in (store.root / task.stage / ".tmp").glob(f"{task.key}.*"):  # KEY.PID.RANDOM
            if work.name.split(".")[1] in pids:
                shutil.rmtree(work, ignore_errors=True)


def _worker_started(parent: int) -> None:
    """Initializer of the pool's workers: a worker exits within about a second of the
    pipeline's process dying, however it died (SIGKILL, the out-of-memory killer). On
    Linux the kernel sends it SIGTERM then (PR_SET_PDEATHSIG); everywhere a thread
    checks once a second that its parent is still the pipeline's process."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), name="geocage-parent-watch", daemon=True).start()


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(1.0)
        if os.getppid() != parent:
            os._exit(1)


def _progress_bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="task", desc="tasks", disable=not enabled or total == 0,
                dynamic_ncols=True, file=sys.stderr)


def summary_lines(tasks: list[Task], report: RunReport) -> list[str]:
    lines = []
    for stage in STAGES:
        if not any(t.stage == stage for t in tasks):
            continue
        counts = report.stage_counts(stage)
        line = f"{stage}: {counts['computed']} computed, {counts['cached']} cached"
        if counts["failed"]:
            line += f", {counts['failed']} failed"
        if counts["blocked"]:
            line += f", {counts['blocked']} blocked"
        lines.append(line)
    return lines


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
                            log=lambda message: None, jobs: int = 1, reuse=()) -> list[Path]:
    """One ``<object>.rrd`` under ``out_dir`` holding every present task recording of that object,
    and ``aggregate.rrd`` with the run's tables and plots; ``jobs`` merges at a time (each
    is a ``rerun rrd route`` process). A merged file that ``out_dir`` already has from the
    same task recordings is kept, and one in a folder of ``reuse`` (earlier runs' recording
    folders) is linked instead of merging again."""
    by_object: dict[str, list[Path]] = {}
    entities: dict[str, list[str]] = {}  # the task entities of each object (aggregate: none, no layout)
    for task in tasks:
        rrd = store.path(task.stage, task.key) / "recording.rrd"
        if rrd.is_file():
            by_object.setdefault(task.label.get("object", task.stage), []).append(rrd)
            if "object" in task.label:
                entities.setdefault(task.label["object"], []).append(entity_path(task.stage, task.label))

    def merge(obj: str, paths: list[Path]) -> Path | None:
        target = out_dir / f"{obj}.rrd"
        # the merged file is remade only when the set of task recordings changed
        sources = target.with_name(f".{obj}.rrd.sources")
        listing = canonical_json([experiment, "recording id", obj, "layout 1"]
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
                recording.merge_recordings(paths, target, recording_id=obj)  # geocage.entities: one rule
            except (RuntimeError, OSError) as exc:  # no rerun tool, a stalled merge: the tables still get published
                log(f"warning: the recordings of {obj} were not merged: {exc}")
                return None
        if obj in entities and not reused:
            try:
                viewer.attach_blueprint(target, viewer.object_blueprint(entities[obj]), recording.APPLICATION_ID)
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
