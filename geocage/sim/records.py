"""The result records the verify and certify stages store (``result.json``,
``certificate.json``): the task's label, its seed, then the simulation's result.

Two helpers: :func:`result_record` builds the record, :func:`write_record` writes it in
the one JSON layout both artefacts use (indent 1, keys sorted), so the same record gives
the same bytes.
"""

from __future__ import annotations

import json
from pathlib import Path

RESULT_LABELS = ("object", "scale", "sample", "hand", "cage")  # the label keys a record starts with


def result_record(label: dict, seed: int, result: dict) -> dict:
    """``label``'s RESULT_LABELS, ``seed``, then ``result``'s keys (a result key of the
    same name wins), in that order."""
    return {**{k: label[k] for k in RESULT_LABELS}, "seed": seed, **result}


def write_record(path: Path, record: dict) -> None:
    """Write a record as JSON (indent 1, sorted keys) to ``path``."""
    with open(path, "w") as handle:
        json.dump(record, handle, indent=1, sort_keys=True)
