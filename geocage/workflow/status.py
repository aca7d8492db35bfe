"""Why a task would be computed: the difference between a task and the artefact its
label had last time.

Every computed task leaves an index entry per label in the store (``<stage>/.index/``,
see :meth:`geocage.workflow.cache.Store.write_index`): per-file hashes of the stage's code, the
exact library versions, its params and its input keys. A task that is not cached is
compared with that entry, and each difference becomes one reason:

    code geocage/sim/shake.py changed
    library pybullet 3.2.6 -> 3.2.7
    param stop: 'end' -> 'decided'
    input grasp (synthesize[cup, 1, 4, net, S2]) changed

Artefacts made before the index existed are found through their ``meta.json`` (same
label, newest first); those record no code, so a code change shows as "code or library
versions changed".
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from geocage.digest import canonical_json
from geocage.workflow.cache import Store, Task, stage_libraries, stage_sources

NEVER = "never computed"


@dataclass
class Plan:
    """What a run of ``tasks`` would do: per task one of "compute", "blocked", "cached",
    and for blocked tasks the inputs they lack."""

    state: dict[str, str]
    missing: dict[str, list[str]]


def plan_states(tasks: list[Task], store: Store, force_stages: set[str] | None) -> tuple[Plan, list]:
    """The state of every task of ``tasks`` (graph order), as :func:`geocage.workflow.run.run_graph`
    would find it: what :func:`~geocage.workflow.run.plan` says needs computing, blocked when an
    input outside the selection (``--only``) is not cached or an input is blocked. Returns
    the plan and the damaged artefacts met, as ``(task name, problem)``."""
    from geocage.workflow.run import RunReport, plan, uncached_inputs

    report = RunReport()
    todo = plan(tasks, store, force_stages, report)
    todo_keys = {t.key for t in todo}
    state = {t.key: "cached" for t in tasks if t.key not in todo_keys}
    missing: dict[str, list[str]] = {}
    selected = {t.key for t in tasks}
    for task in todo:  # graph order: an input's state is known before its reader's
        lacking = uncached_inputs(task, selected, store) + [d.name for d in task.inputs.values()
                                                            if state.get(d.key) == "blocked"]
        state[task.key] = "blocked" if lacking else "compute"
        if lacking:
            missing[task.key] = lacking
    return Plan(state, missing), report.damaged


class Explainer:
    """Reasons why tasks are not cached, reading each stage's index once."""

    def __init__(self, store: Store):
        self.store = store
        self._from_meta: dict[str, dict[str, dict]] = {}

    def previous(self, task: Task) -> dict | None:
        """What the task's label was last computed from, or None if it never was."""
        entry = self.store.read_index(task.stage, task.label)
        if entry is not None:
            return entry
        if task.stage not in self._from_meta:
            self._from_meta[task.stage] = self._scan_meta(task.stage)
        return self._from_meta[task.stage].get(canonical_json(task.label))

    def _scan_meta(self, stage: str) -> dict[str, dict]:
        """Newest artefact per label among the stage's meta.json files (older stores)."""
        newest: dict[str, tuple[float, dict]] = {}
        folder = self.store.root / stage
        for meta_path in folder.glob("*/meta.json") if folder.is_dir() else []:
            try:
                meta = json.loads(meta_path.read_text())
                mtime = meta_path.stat().st_mtime
            except (OSError, ValueError):
                continue
            label = canonical_json(meta.get("label", {}))
            if label not in newest or mtime > newest[label][0]:
                entry = {"key": meta.get("key"), "params": meta.get("params", {}),
                         "inputs": {n: {"key": k, "task": ""} for n, k in meta.get("inputs", {}).items()}}
                if "code" in meta:
                    entry["code"] = meta["code"]
                newest[label] = (mtime, entry)
        return {label: entry for label, (_, entry) in newest.items()}

    def reasons(self, task: Task, *, forced: bool = False) -> list[str]:
        """Why ``task`` would be computed (empty when it is cached and not forced)."""
        problem = self.store.check(task.stage, task.key)
        if problem is None:
            return ["forced (--force)"] if forced else []
        if problem != "missing":
            return [f"damaged: {problem}"]
        before = self.previous(task)
        if before is None:
            return [NEVER]
        if before.get("key") == task.key:
            return ["its artefact was removed (gc or by hand)"]
        reasons = []
        if "code" in before:
            now = stage_sources(task.stage)
            for path in sorted(set(now) | set(before["code"])):
                if path not in before["code"]:
                    reasons.append(f"code {path} added")
                elif path not in now:
                    reasons.append(f"code {path} no longer read")
                elif now[path] != before["code"][path]:
                    reasons.append(f"code {path} changed")
            libs_now = stage_libraries(task.stage)
            for lib in sorted(set(libs_now) | set(before.get("libraries", {}))):
                old, new = before.get("libraries", {}).get(lib, "absent"), libs_now.get(lib, "absent")
                if old != new:
                    reasons.append(f"library {lib} {old} -> {new}")
        reasons += [f"param {name}: {old} -> {new}" for name, old, new in param_changes(before["params"], task.params)]
        for name, dep in sorted(task.inputs.items()):
            old = before.get("inputs", {}).get(name, {}).get("key")
            if old is None:
                reasons.append(f"input {name} ({dep.name}) added")
            elif old != dep.key:
                reasons.append(f"input {name} ({dep.name}) changed")
        if not reasons:
            reasons.append("code or library versions changed" if "code" not in before
                           else "the key's recipe changed (an older version of this tool)")
        return reasons


def param_changes(old: dict, new: dict, prefix: str = "") -> list[tuple[str, str, str]]:
    """(dotted name, old, new) of every parameter that differs, nested dicts flattened;
    values as ``repr``, "(unset)" where a side lacks the key."""
    changes = []
    for name in sorted(set(old) | set(new)):
        a, b = old.get(name, _UNSET), new.get(name, _UNSET)
        if isinstance(a, dict) and isinstance(b, dict):
            changes += param_changes(a, b, f"{prefix}{name}.")
        elif canonical_json(_plain(a)) != canonical_json(_plain(b)):
            changes.append((prefix + name, _show(a), _show(b)))
    return changes


class _Unset:
    pass


_UNSET = _Unset()


def _plain(value):
    return "\0unset" if value is _UNSET else value


def _show(value) -> str:
    return "(unset)" if value is _UNSET else repr(value)
