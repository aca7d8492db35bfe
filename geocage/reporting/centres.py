"""Entity paths of tasks that grasp a centre other than Table I's (synthesize.rankings / candidates).

Kept apart from :mod:`geocage.reporting.entities`, which every stage's code identity holds:
this rule is read by the executor, the merge of recordings and the aggregate only.
"""

from __future__ import annotations

from geocage.reporting.entities import entity_path


def task_entity(stage: str, label: dict) -> str:
    """:func:`~geocage.reporting.entities.entity_path`, then ``<ranking>/n<rank>`` when the
    label names a ranking (a task that is not Table I's)."""
    path = entity_path(stage, label)
    if "ranking" in label:
        path += f"/{label['ranking']}/n{label['rank']}"
    return path
