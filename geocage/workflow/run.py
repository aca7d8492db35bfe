"""Running the graph: what is not cached is computed in dependency order, in this
process or a pool of worker processes (or by an executor given, as pipeline.py gives a
Dask cluster's after geocage.workflow.cluster checked its workers); a failed task blocks
only the tasks that need its output. Ctrl-C and SIGTERM stop the workers and keep every
finished artefact; progress and the closing summary lines.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import heapq
import multiprocessing
import os
import shutil
import signal
import sys
import threading
import time
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field

from geocage.workflow import scheduling
from geocage.workflow.cache import Store, Task
from geocage.workflow.execute import execute_safely
from geocage.workflow.graph import STAGES
from geocage.workflow.memory import keep_freed_memory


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
    disk_full: str | None = None  # the task that found the store's disk full: the run stopped there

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


class _Schedule:
    """The tasks of a run still to compute, in dependency order: a heap of ready tasks by
    bottom level (long chains first, then graph order), how many inputs each task still
    waits for, and the tasks that failed or are blocked."""

    def __init__(self, todo: list[Task], report: RunReport, bar):
        self.report, self.bar = report, bar
        self.keys = {t.key for t in todo}
        self.priority = scheduling.bottom_levels(todo)
        self.order = {t.key: index for index, t in enumerate(todo)}
        self.children: dict[str, list[Task]] = {t.key: [] for t in todo}  # dependants inside todo
        self.waits: dict[str, int] = {}  # how many of its inputs each task still waits for
        for task in todo:
            deps = {dep.key for dep in task.inputs.values() if dep.key in self.keys}
            self.waits[task.key] = len(deps)
            for dep in deps:
                self.children[dep].append(task)
        self.ready = [self._entry(t) for t in todo if self.waits[t.key] == 0]
        heapq.heapify(self.ready)
        self.failed: set[str] = set()

    def _entry(self, task: Task) -> tuple:
        return -self.priority[task.key], self.order[task.key], task

    def pop(self) -> Task | None:
        """The next ready task that has not failed, or None when none is ready."""
        while self.ready:
            _, _, task = heapq.heappop(self.ready)
            if task.key not in self.failed:
                return task
        return None

    def block(self, task: Task, reason: str) -> None:
        """Mark ``task`` and, transitively, everything that reads it as not run."""
        stack = [(task, reason)]
        while stack:
            current, why = stack.pop()
            if current.key in self.failed:
                continue
            self.failed.add(current.key)
            self.report.blocked.append((current.name, why))
            self.bar.update(1)
            stack.extend((child, "an input task failed") for child in self.children[current.key])

    def fail(self, task: Task) -> None:
        """``task`` failed: it and everything downstream of it will not run."""
        self.failed.add(task.key)
        for child in self.children[task.key]:
            self.block(child, "an input task failed")

    def retry(self, task: Task) -> None:
        """Put ``task`` back among the ready ones (its worker died before it finished)."""
        heapq.heappush(self.ready, self._entry(task))

    def release(self, task: Task) -> None:
        """``task`` is done: its dependants whose inputs are all done become ready."""
        for child in self.children[task.key]:
            self.waits[child.key] -= 1
            if self.waits[child.key] == 0 and child.key not in self.failed:
                heapq.heappush(self.ready, self._entry(child))


def _record(report: RunReport, task: Task, result: dict, log) -> bool:
    """Count one finished task's result in ``report`` and log its error or warnings;
    False if it failed."""
    if result["status"] == "failed":
        report.failed.append((task.name, result["error"]))
        report.tracebacks[task.name] = result.get("traceback", "")
        log(f"error: {task.name}: {result['error']}")
        return False
    report.count(report.computed if result["status"] == "computed" else report.cached, task.stage)
    for message in result.get("warnings", []):
        report.warnings.append((task.name, message))
        log(f"warning: {task.name}: {message}")
    return True


def _own_executor(jobs: int) -> cf.Executor:
    """This process for one job, else a pool of ``jobs`` worker processes. Spawned, not
    forked: the parent has rerun's threads running, and fork copies locks held by them."""
    if jobs <= 1:
        keep_freed_memory()
        return _InlineExecutor()
    return cf.ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
                                  initializer=_worker_started, initargs=(os.getpid(),))


def run_graph(tasks: list[Task], store: Store, *, force_stages: set[str] | None = None, jobs: int | None = 1,
              executor: cf.Executor | None = None, progress: bool = True, log=print) -> RunReport:
    """Compute every task of ``tasks`` that is not cached; return counts and failures.

    Ready tasks start in the order of their bottom level (geocage.workflow.scheduling: long
    chains first); with this function's own pool at most ``jobs`` run at a time, so
    the choice is made when a worker is free. ``jobs=None`` picks the number of workers
    (:func:`geocage.workflow.scheduling.auto_jobs`: one when the work is too small for a pool)."""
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
    bar = _progress_bar(len(todo), progress)
    schedule = _Schedule(todo, report, bar)
    # artefacts known whole: verified by plan() or committed in this run; only other
    # inputs (those of --only, outside the selection) need checking before a task starts
    whole = {t.key for t in tasks if t.key not in todo_keys}
    running: dict[cf.Future, Task] = {}
    own_executor = executor is None
    if executor is None:
        executor = _own_executor(jobs)
    limit = max(jobs, 1) if own_executor else len(todo) + 1  # a Dask cluster schedules by itself
    deaths = _WorkerDeaths()
    try:
        while (schedule.ready and not report.disk_full) or running:
            while (len(running) < limit and not report.disk_full and not deaths.alone(running)
                   and (task := schedule.pop()) is not None):
                missing = uncached_inputs(task, whole, store)
                if missing:
                    schedule.block(task, f"needs {', '.join(missing)}, not cached")
                    continue
                if task.key in deaths.suspects and running:  # a suspect runs alone: wait for the others
                    schedule.retry(task)
                    break
                running[executor.submit(execute_safely, task.spec(store.root), task.key in forced)] = task
            if not running:
                continue
            done, _ = cf.wait(list(running), return_when=cf.FIRST_COMPLETED)
            if own_executor and any(_pool_broke(f) for f in done):  # a worker process died
                lost = list(running.values())
                running.clear()
                _stop_workers(executor, store, lost)  # the pool's other workers go too, with their work folders
                executor.shutdown(wait=False, cancel_futures=True)
                executor = _own_executor(jobs)
                for task in sorted(lost, key=lambda t: schedule.order[t.key]):
                    error = deaths.lost(task, alone=len(lost) == 1)
                    if error is None:
                        schedule.retry(task)
                        continue
                    bar.update(1)
                    _record(report, task, {"status": "failed", "error": error}, log)
                    schedule.fail(task)
                continue
            for future in sorted(done, key=lambda f: schedule.order[running[f].key]):
                task = running.pop(future)
                if _killed_worker(future) and task.key not in deaths.suspects:
                    # distributed counts every task a dying worker held, not only the one that killed it:
                    # which one it was shows when the task runs alone
                    deaths.suspects.add(task.key)
                    schedule.retry(task)
                    continue
                result = _result(future)
                deaths.suspects.discard(task.key)
                if result.get("disk_full"):  # stop: every further task would fail the same way
                    report.disk_full = report.disk_full or task.name
                    continue
                bar.update(1)
                bar.set_postfix_str(task.name, refresh=False)
                if not _record(report, task, result, log):
                    schedule.fail(task)
                    continue
                whole.add(task.key)
                schedule.release(task)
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


MAX_LONE_DEATHS = 2  # a task whose worker dies this often while it runs alone is reported failed


class _WorkerDeaths:
    """Tasks whose worker process died under them (a crash in a library, SIGKILL, the
    out-of-memory killer). When the pool breaks, every task it was running is lost and
    becomes a suspect; a suspect runs again, alone, so that a worker that dies then died of it.
    A task that kills its worker ``MAX_LONE_DEATHS`` times alone fails with a message; the
    rest of the run goes on. (On a Dask cluster distributed retries a task whose worker died
    and gives up with KilledWorker, counting every task the worker held; such a task becomes a
    suspect and runs again alone, and a KilledWorker then is its failure, :func:`_result`.)"""

    def __init__(self):
        self.suspects: set[str] = set()
        self.count: dict[str, int] = {}

    def alone(self, running: dict) -> bool:
        """Whether a suspect is running (then nothing else starts)."""
        return any(task.key in self.suspects for task in running.values())

    def lost(self, task: Task, alone: bool) -> str | None:
        """Record that ``task`` was lost with its pool; None to retry it, or the failure message."""
        if alone and task.key in self.suspects:
            self.count[task.key] = self.count.get(task.key, 0) + 1
            if self.count[task.key] >= MAX_LONE_DEATHS:
                return (f"its worker process died {self.count[task.key]} times while computing it alone (a crash "
                        "in a library, a signal, or the out-of-memory killer); not retried again")
        self.suspects.add(task.key)
        return None


def _pool_broke(future: cf.Future) -> bool:
    return not future.cancelled() and isinstance(future.exception(), BrokenProcessPool)


def _killed_worker(future: cf.Future) -> bool:
    """Whether a Dask cluster gave up on the task because the workers holding it died
    (KilledWorker; the cluster's own exceptions are not importable here)."""
    return not future.cancelled() and type(future.exception()).__name__ == "KilledWorker"


def _result(future: cf.Future) -> dict:
    """The task's result; a worker that died under it on a Dask cluster (KilledWorker), also
    when it ran alone, becomes the task's failure, so the rest of the run goes on."""
    if _killed_worker(future):
        return {"status": "failed", "error": f"its worker process died every time the cluster ran it, alone too "
                                              f"(distributed gave up: {future.exception()})"}
    return future.result()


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
    checks once a second that its parent is still the pipeline's process. It keeps the
    memory it frees (geocage.workflow.memory)."""
    keep_freed_memory()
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


