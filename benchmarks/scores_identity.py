"""Whether a code change left the scores artefacts as they were: the default run's scores tasks
built by two checkouts (their keys differ when the scores' code changed), each artefact's files
compared byte for byte in one store.

    python benchmarks/scores_identity.py --before /path/to/worktree-at-the-old-commit [--store data/derived]

Both checkouts' ``python pipeline.py --until scores`` must have run on the store. Prints and
writes ``benchmarks/results/scores_identity.csv`` (one row per scores task: both keys, whether
scores.npz and the summary are identical).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from machine import write_rows

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "scores_identity.csv"
KEYS = """
import json
from pathlib import Path
from geocage.workflow.params import load_params
from geocage.workflow.graph import build_graph
params, base = load_params(Path('params.yaml'))
print(json.dumps({t.name: t.key for t in build_graph(params, base) if t.stage == 'scores'}))
"""


def scores_keys(checkout: Path) -> dict[str, str]:
    done = subprocess.run([sys.executable, "-c", KEYS], cwd=checkout, capture_output=True, text=True, check=True,
                          env={"PYTHONPATH": str(checkout), "PATH": "/usr/bin:/bin"})
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--before", required=True, help="a checkout (git worktree) of the commit before")
    parser.add_argument("--store", default=str(ROOT / "data" / "derived"))
    args = parser.parse_args()
    before, after = scores_keys(Path(args.before)), scores_keys(ROOT)
    store = Path(args.store) / "scores"
    rows = []
    for name, key in before.items():
        old, new = store / key, store / after[name]
        if not (old / "meta.json").is_file() or not (new / "meta.json").is_file():
            raise SystemExit(f"{name}: not in {store} under both keys; run pipeline.py --until scores in both checkouts")
        summary = json.loads((old / "meta.json").read_text())["summary"] == \
            json.loads((new / "meta.json").read_text())["summary"]
        rows.append({"task": name, "key_before": key, "key_after": after[name],
                     "scores_npz_identical": (old / "scores.npz").read_bytes() == (new / "scores.npz").read_bytes(),
                     "summary_identical": summary})
    write_rows(RESULTS, rows)
    changed = sum(r["key_before"] != r["key_after"] for r in rows)
    same = sum(r["scores_npz_identical"] and r["summary_identical"] for r in rows)
    print(f"{len(rows)} scores tasks: {changed} keys changed, {same} with identical scores.npz and summary")
    return 0 if same == len(rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
