"""Which task to start next, and whether a pool of workers pays off.

List scheduling by *bottom level*: a task's priority is its own estimated time plus
the longest chain of estimated times below it in the graph, so the work that holds up
the most (CoACD on a big mesh, the noise-to-remesh chain of an object, closed nets at
scale 1) starts first and two workers finish together instead of one waiting for the
other's last long task.

The estimates are rough medians of the committed full run on 2 cores (seconds per
task, ``reports/timings.csv``); only their order matters, and a wrong guess costs some
balance, never a result.
"""

from __future__ import annotations

from typing import Iterable

from geocage.workflow.cache import Task

# median seconds per task of the full default run (benchmarks/results/bench_full.csv)
STAGE_SECONDS = {"load": 0.4, "noise": 0.03, "reconstruct": 5.0, "remesh": 3.3, "decompose": 20.0,
                 "scores": 0.1, "synthesize": 0.35, "verify": 0.5, "certify": 0.8, "aggregate": 1.5}
# verify of a net at scale <= 1: a closed net of ~1000 spheres around the whole object
CLOSED_NET_VERIFY_SECONDS = 2.5
# what starting a pool of spawned workers costs (imports of numpy, open3d, pybullet, ...)
POOL_START_SECONDS = 10.0

__all__ = ["estimated_seconds", "bottom_levels", "auto_jobs"]


def estimated_seconds(task: Task) -> float:
    """Rough run time of one task, seconds."""
    if task.stage == "verify" and task.label.get("hand") == "net" and float(task.label.get("scale", 0)) <= 1.0:
        return CLOSED_NET_VERIFY_SECONDS
    return STAGE_SECONDS.get(task.stage, 1.0)


def bottom_levels(todo: Iterable[Task]) -> dict[str, float]:
    """``{key: estimated seconds of the task plus of its longest chain of dependants}``
    among ``todo`` (given inputs before the tasks that read them, as build_graph does)."""
    todo = list(todo)
    keys = {t.key for t in todo}
    children: dict[str, list[str]] = {t.key: [] for t in todo}
    for task in todo:
        for dep in task.inputs.values():
            if dep.key in keys:
                children[dep.key].append(task.key)
    level: dict[str, float] = {}
    for task in reversed(todo):
        below = max((level[c] for c in children[task.key]), default=0.0)
        level[task.key] = estimated_seconds(task) + below
    return level


def auto_jobs(todo: Iterable[Task], cores: int) -> int:
    """Workers for ``--jobs auto``: one (no pool) when the estimated work is less than
    what starting a pool costs, else every core."""
    work = sum(estimated_seconds(t) for t in todo)
    return 1 if cores <= 1 or work < 2.0 * POOL_START_SECONDS else cores
