"""How far results move between two environments: two full runs of the same commit and
params, each with its own store, compared row by row.

    python benchmarks/compare_environments.py reports/ /work/reportsB/ \
        --stores data/derived /work/storeB --names locked older \
        --out benchmarks/results/environments.md

Each reports folder must hold ``results.csv`` and ``run.json`` of a complete run (the
environment is read from ``run.json``). With ``--stores``, the remeshed meshes are
compared too (vertex count and genus per object and sample, from ``meta.json``).
Writes a Markdown summary: the libraries that differ, per hand and cage the mean success
in each environment, the share of rows whose S (and W) differ, and the verdict flips.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd

KEYS = ["object", "scale", "sample", "hand", "cage"]
WATCHED = ("numpy", "scipy", "open3d", "pymeshlab", "gpytoolbox", "potpourri3d", "coacd", "pybullet", "trimesh",
           "manifold3d", "rerun-sdk")


def remesh_summaries(store: Path) -> pd.DataFrame:
    """Per (object, sample): vertices and genus of the remeshed mesh each label was last
    computed as (the store's index, ``remesh/.index/``), so older artefacts in the same
    store do not count."""
    rows = []
    for entry_path in sorted((store / "remesh" / ".index").glob("*.json")):
        entry = json.loads(entry_path.read_text())
        meta_path = store / "remesh" / entry["key"] / "meta.json"
        if not meta_path.is_file():
            continue
        meta = json.loads(meta_path.read_text())
        rows.append({"object": meta["label"]["object"], "sample": meta["label"]["sample"],
                     "vertices": meta["summary"]["vertices"], "genus": meta["summary"]["genus"]})
    return pd.DataFrame(rows)


def compare(a: Path, b: Path, names: tuple[str, str], stores: tuple[Path, Path] | None) -> str:
    ra, rb = pd.read_csv(a / "results.csv"), pd.read_csv(b / "results.csv")
    env_a = json.loads((a / "run.json").read_text())["environment"]
    env_b = json.loads((b / "run.json").read_text())["environment"]
    merged = ra.merge(rb, on=KEYS, suffixes=("_a", "_b"), validate="one_to_one")
    if len(merged) != len(ra) or len(merged) != len(rb):
        raise SystemExit(f"the runs hold different rows: {len(ra)} and {len(rb)}, {len(merged)} in common")
    lines = [f"# Results in two environments: {names[0]} and {names[1]}", ""]
    lines += [f"| | {names[0]} | {names[1]} |", "|---|---|---|",
              f"| CPU | {env_a['cpu']} ({env_a['cores']} cores) | {env_b['cpu']} ({env_b['cores']} cores) |",
              f"| Python | {env_a['python']} | {env_b['python']} |"]
    for lib in WATCHED:
        va, vb = env_a["libraries"].get(lib, "absent"), env_b["libraries"].get(lib, "absent")
        lines.append(f"| {lib} | {va} | {vb}{' (differs)' if va != vb else ''} |")
    lines.append("")
    n = len(merged)
    s_diff = (merged["sphere_score_pi_a"] - merged["sphere_score_pi_b"]).abs()
    w_diff = (merged["winding_pi_a"] - merged["winding_pi_b"]).abs()
    flips = merged[merged["passed_a"] != merged["passed_b"]]
    lines += [f"Rows: {n}. S differs (by more than 1e-9 π) in {int((s_diff > 1e-9).sum())} rows "
              f"({100 * (s_diff > 1e-9).mean():.1f} %), by at most {s_diff.max():.3f} π (median of those that "
              f"differ {s_diff[s_diff > 1e-9].median() if (s_diff > 1e-9).any() else 0:.3f} π); "
              f"W differs in {int((w_diff > 1e-9).sum())}. The verdict flips in **{len(flips)} of {n} grasps "
              f"({100 * len(flips) / n:.1f} %)**: {int((flips['passed_a'] & ~flips['passed_b']).sum())} pass only "
              f"with {names[0]}, {int((~flips['passed_a'] & flips['passed_b']).sum())} only with {names[1]}.", ""]
    if stores is not None:
        ma, mb = remesh_summaries(stores[0]), remesh_summaries(stores[1])
        mm = ma.merge(mb, on=["object", "sample"], suffixes=("_a", "_b"))
        lines += [f"Remeshed meshes: {len(mm)}; the vertex count differs in "
                  f"{int((mm['vertices_a'] != mm['vertices_b']).sum())}, the genus in "
                  f"{int((mm['genus_a'] != mm['genus_b']).sum())}.", ""]
    lines += ["Mean success per hand and cage (% of the 12 rows' grasps):", "",
              f"| hand | cage | {names[0]} | {names[1]} | difference (points) | flips |", "|---|---|---|---|---|---|"]
    for (hand, cage), group in merged.groupby(["hand", "cage"], sort=True):
        pa, pb = 100 * group["passed_a"].mean(), 100 * group["passed_b"].mean()
        lines.append(f"| {hand} | {cage} | {pa:.1f} | {pb:.1f} | {pb - pa:+.1f} | "
                     f"{int((group['passed_a'] != group['passed_b']).sum())} of {len(group)} |")
    lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("a", type=Path, help="reports folder of the first run")
    parser.add_argument("b", type=Path, help="reports folder of the second run")
    parser.add_argument("--names", nargs=2, default=("A", "B"))
    parser.add_argument("--stores", nargs=2, type=Path, help="the two runs' stores (remeshed meshes compared)")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    text = compare(args.a, args.b, tuple(args.names), tuple(args.stores) if args.stores else None)
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
