"""Success per hand, cage and object of an experiment's results.csv, as Markdown.

    python benchmarks/summarize_extra.py [reports/extra/results.csv] [--hands pr2_gripper,panda_hand,xarm_gripper]

One table per cage: a row per object (both scales and all samples pooled, with the number
of grasps), a column per hand, then the mean over objects; and the share of each hand's
passes that its caging certificate found no escape for (``caged``) where certify ran.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parent.parent


def summary(results: pd.DataFrame, hands: list[str] | None = None) -> str:
    results = results[results["hand"].astype(bool)]
    hands = hands or list(dict.fromkeys(results["hand"]))
    lines = []
    for cage in ("S2", "S1"):
        rows = results[(results["cage"] == cage) & results["hand"].isin(hands)]
        if rows.empty:
            continue
        present = [h for h in hands if (rows["hand"] == h).any()]
        lines += [f"**{cage}**, passes / grasps (scales and samples pooled)", "",
                  "| object | " + " | ".join(present) + " |", "|---|" + "---|" * len(present)]
        for obj, group in rows.groupby("object", sort=False):
            cells = []
            for hand in present:
                g = group[group["hand"] == hand]
                cells.append(f"{int(g['passed'].sum())}/{len(g)}" if len(g) else "")
            lines.append(f"| {obj} | " + " | ".join(cells) + " |")
        means = []
        for hand in present:
            g = rows[rows["hand"] == hand]
            caged = ""
            if "certificate" in g and g["certificate"].isin(("escaped", "no_escape_found")).any():
                held = g[g["passed"].astype(bool)]
                if len(held):
                    caged = f", {100 * (held['certificate'] == 'no_escape_found').mean():.0f} % of passes caged"
            means.append(f"**{100 * g['passed'].mean():.1f} %**{caged}")
        lines += ["| all | " + " | ".join(means) + " |", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="?", default=str(ROOT / "reports/extra/results.csv"))
    parser.add_argument("--hands", default="", help="comma-separated hands, in column order (default: all)")
    args = parser.parse_args(argv)
    results = pd.read_csv(args.results, keep_default_na=False)
    results["passed"] = results["passed"].astype(str).str.lower() == "true"
    print(summary(results, [h for h in args.hands.split(",") if h] or None))
    return 0


if __name__ == "__main__":
    sys.exit(main())
