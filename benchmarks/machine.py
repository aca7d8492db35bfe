"""What machine a benchmark ran on, for its CSV and printout, and writing that CSV."""

from __future__ import annotations

import csv
import os
import platform
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from geocage.workflow.provenance import cpu_model  # noqa: E402  (one definition, shared with run.json)


def describe() -> str:
    """``"AMD EPYC, 2 cores, Python 3.11.7"``."""
    return f"{cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}"


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def write_rows(path: Path, rows: list[dict], lineterminator: str = "\n") -> None:
    """Write ``rows`` to the CSV file ``path`` (its folder made if missing), the first row's
    keys as the header."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]), lineterminator=lineterminator)
        writer.writeheader()
        writer.writerows(rows)
