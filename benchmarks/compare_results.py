"""Are two runs' results the same, but for the artefact keys? Compares ``results.csv``
row by row on every column except the task keys (``verify_key``, ``certify_key``) and
``table1.csv`` byte for byte.

    python benchmarks/compare_results.py 75bfdfa:reports reports

Each side is a reports folder, or ``REV:FOLDER`` for a folder as a git commit has it.
Exits 1 and lists the differing rows and columns when they differ.
"""

from __future__ import annotations

import argparse
import io
import subprocess
import sys
from pathlib import Path

import pandas as pd

LABELS = ["object", "scale", "sample", "hand", "cage"]
KEY_COLUMNS = ("verify_key", "certify_key")


def read(side: str, name: str) -> bytes:
    """The bytes of ``name`` in a reports folder, or in ``REV:FOLDER`` of the git history."""
    if ":" in side and not Path(side).exists():
        rev, folder = side.split(":", 1)
        return subprocess.run(["git", "show", f"{rev}:{folder.rstrip('/')}/{name}"], check=True,
                              capture_output=True).stdout
    return (Path(side) / name).read_bytes()


def compare(before: str, after: str) -> list[str]:
    """Differences between the two sides, one line each (empty when the results agree)."""
    old = pd.read_csv(io.BytesIO(read(before, "results.csv")))
    new = pd.read_csv(io.BytesIO(read(after, "results.csv")))
    problems = []
    if list(old.columns) != list(new.columns):
        problems.append(f"results.csv columns differ: {list(old.columns)} vs {list(new.columns)}")
        return problems
    columns = [c for c in old.columns if c not in KEY_COLUMNS]
    old, new = old.sort_values(LABELS).reset_index(drop=True), new.sort_values(LABELS).reset_index(drop=True)
    if len(old) != len(new) or not old[LABELS].equals(new[LABELS]):
        problems.append(f"results.csv rows differ: {len(old)} vs {len(new)} tasks")
        return problems
    for column in columns:
        same = (old[column] == new[column]) | (old[column].isna() & new[column].isna())
        for index in (~same).to_numpy().nonzero()[0]:
            label = ", ".join(str(old.loc[index, k]) for k in LABELS)
            problems.append(f"results.csv [{label}] {column}: {old.loc[index, column]!r} -> {new.loc[index, column]!r}")
    if read(before, "table1.csv") != read(after, "table1.csv"):
        problems.append("table1.csv differs")
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("before")
    parser.add_argument("after")
    args = parser.parse_args(argv)
    problems = compare(args.before, args.after)
    rows = len(pd.read_csv(io.BytesIO(read(args.after, "results.csv"))))
    if problems:
        print(f"{len(problems)} difference(s):")
        print("\n".join(f"  {line}" for line in problems[:200]))
        return 1
    print(f"identical: all {rows} rows of results.csv (every column but {', '.join(KEY_COLUMNS)}) "
          f"and table1.csv byte for byte")
    return 0


if __name__ == "__main__":
    sys.exit(main())
