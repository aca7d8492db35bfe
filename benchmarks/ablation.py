"""What the ablation scripts share: their command line, running the pipeline with overrides, and
reading the verify results of a run back from the store."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from geocage.workflow.cache import Store  # noqa: E402
from geocage.workflow.graph import build_graph  # noqa: E402
from geocage.workflow.params import load_params  # noqa: E402
from geocage.workflow.selection import parse_where, select  # noqa: E402


def ablation_parser(doc: str) -> argparse.ArgumentParser:
    """``--params``, ``--store``, ``--reports`` and ``--jobs``, with the project's defaults."""
    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--params", default=str(ROOT / "params.yaml"))
    parser.add_argument("--store", default=str(ROOT / "data" / "derived"))
    parser.add_argument("--reports", default=str(ROOT / "reports"))
    parser.add_argument("--jobs", type=int, default=2)
    return parser


def run_pipeline(params, store, reports, jobs: int, *overrides: str, until: str | None = None,
                 where: str | None = None) -> None:
    """``pipeline.py`` with ``-P`` overrides, publishing to ``reports`` (up to ``until``, only the
    tasks ``where`` selects: pipeline.py's ``--where``)."""
    command = [sys.executable, str(ROOT / "pipeline.py"), "--params", str(params), "--store", str(store),
               "--reports", str(reports), "--jobs", str(jobs), "--no-progress", "--no-recordings"]
    command += [f"-P{o}" for o in overrides]
    if until:
        command += ["--until", until]
    if where:
        command += ["--where", where]
    print("$", " ".join(command[1:]), flush=True)
    subprocess.run(command, check=True, cwd=ROOT)


def verify_table(params: Path, store: Store, overrides: list[str], hands=None, where: str | None = None,
                 fields=("passed", "fell")) -> pd.DataFrame:
    """Every verify task's label and result ``fields`` (passed and fell by default) under the
    params with ``overrides`` (``-P`` strings), read from the store (the tasks must have run);
    only ``hands`` (names) and the tasks ``where`` selects (pipeline.py's ``--where``) if given."""
    loaded, base = load_params(params, overrides)
    tasks = build_graph(loaded, base)
    if where:
        tasks = select(tasks, until="verify", where=parse_where(where))
    rows = []
    for task in tasks:
        if task.stage != "verify" or (hands is not None and task.label["hand"] not in hands):
            continue
        if store.check(task.stage, task.key) is not None:
            raise SystemExit(f"verify{task.label} with {' '.join(overrides) or 'the params'} is not computed: "
                             "run the pipeline first")
        result = json.loads((store.path(task.stage, task.key) / "result.json").read_text())
        rows.append({**task.label, **{k: bool(result[k]) if k in ("passed", "fell") else result[k] for k in fields}})
    return pd.DataFrame(rows)
