"""Choosing tasks: ``--until``, ``--only`` and ``--where`` (labels, ``|`` between values)
select a part of the graph and exactly the tasks it needs."""

from __future__ import annotations

from geocage.workflow.cache import Task

LABEL_KEYS = ("object", "sample", "scale", "hand", "cage", "replicate", "ranking", "rank")


def label_of(task: Task, name: str):
    """A task's label ``name``, or None; a verify task without ``replicate`` is replicate 1; the
    ``ranking`` and ``rank`` of a task of synthesize.rankings / candidates whose label is Table I's
    come from its tags (geocage.workflow.graph)."""
    if name == "replicate" and task.stage == "verify":
        return task.label.get("replicate", 1)
    if name in ("ranking", "rank") and name not in task.label:
        return task.context.get("tags", {}).get(name)
    return task.label.get(name)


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
            have = {label_text(label_of(t, name)) for t in chosen if label_of(t, name) is not None}
            unknown = sorted(values - have)
            if unknown:
                raise ValueError(f"--where {name}={'|'.join(sorted(values))}: no task has {name} "
                                 f"{', '.join(unknown)} (there are: {', '.join(sorted(have)) or 'none'})")
        chosen = [t for t in chosen
                  if all(label_of(t, name) is not None and label_text(label_of(t, name)) in values
                         for name, values in where.items())]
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
