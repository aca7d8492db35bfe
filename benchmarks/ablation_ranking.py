"""Ablation: Table I with the paper's ranking against the holdable ranking, on the same cached meshes.

    python benchmarks/ablation_ranking.py [--params params.yaml] [--jobs 2] [--store data/derived]

Runs the pipeline three times on one store (the noisy meshes, remeshes and convex parts
are computed once and shared):

1. ``scores.ranking: holdable`` (the default params: this run also publishes ``reports/``);
2. ``scores.ranking: paper`` (reports into a temporary folder);
3. ``scores.hop_distance: edges`` up to ``scores`` with each ranking, for the curvature column.

and writes ``reports/ranking_ablation.md`` and ``reports/ranking_ablation.png``: every cell's
success rate under both rankings with 95 % Wilson intervals, the mean over the 12 rows per
hand, the curvature column under both hop counts beside the paper's, and where the chosen
centres moved (share of samples whose centre changed and the median distance it moved on
the noisy mesh, in units of R_b).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ablation import ablation_parser, run_pipeline  # noqa: E402

from geocage.mesh.io import read_ply  # noqa: E402
from geocage.reporting.tables import HAND_TITLES, wilson_interval  # noqa: E402
from geocage.workflow.cache import Store  # noqa: E402
from geocage.workflow.graph import build_graph  # noqa: E402
from geocage.workflow.params import load_params  # noqa: E402

RANKINGS = ("paper", "holdable")


def scores_table(params_path: Path, store: Path, *overrides: str) -> pd.DataFrame:
    """The scores stage's summary of every (object, sample, scale) for the given overrides."""
    import json

    params, base = load_params(params_path, list(overrides))
    rows = []
    for task in build_graph(params, base):
        if task.stage != "scores":
            continue
        meta = json.loads((store.path(task.stage, task.key) / "meta.json").read_text())
        summary = meta["summary"]
        mesh = task.inputs["mesh"]
        rows.append({**task.label, "sphere_score_pi": summary["best_sphere_score_pi"],
                     "sphere_vertex": summary["best_sphere_vertex"], "circle_vertex": summary["best_circle_vertex"],
                     "mesh": str(store.path(mesh.stage, mesh.key) / "mesh.ply")})
    return pd.DataFrame(rows)


def moved(paper: pd.DataFrame, holdable: pd.DataFrame) -> pd.DataFrame:
    """Per object and scale: how many samples' centres changed and how far (object units)."""
    merged = paper.merge(holdable, on=["object", "sample", "scale"], suffixes=("_paper", "_holdable"))
    out = []
    for (obj, scale), cell in merged.groupby(["object", "scale"], sort=False):
        row = {"object": obj, "scale": scale}
        for cage, column in (("S2", "sphere_vertex"), ("S1", "circle_vertex")):
            distances = []
            for _, r in cell.iterrows():
                vertices, _ = read_ply(Path(r["mesh_paper"]))
                distances.append(float(np.linalg.norm(vertices[int(r[f"{column}_paper"])]
                                                      - vertices[int(r[f"{column}_holdable"])])))
            distances = np.asarray(distances)
            row[f"{cage}_moved"] = int((distances > 0).sum())
            row[f"{cage}_samples"] = len(distances)
            row[f"{cage}_distance"] = float(np.median(distances[distances > 0])) if (distances > 0).any() else 0.0
        out.append(row)
    return pd.DataFrame(out)


def success(results: pd.DataFrame) -> pd.DataFrame:
    runs = results[results["hand"].fillna("") != ""]
    table = runs.groupby(["object", "scale", "cage", "hand"], sort=False)["passed"].agg(["sum", "count"])
    return table.reset_index()


def cell(k: int, n: int) -> str:
    low, high = wilson_interval(k, n)
    return f"{100 * k / n:.0f} % ({100 * low:.0f}–{100 * high:.0f})"


def write_report(results: dict, curvature: dict, moves: pd.DataFrame, paper_table: pd.DataFrame,
                 out: Path) -> None:
    lines = ["# Ranking ablation: the paper's ranking against `holdable`", "",
             "Made by `python benchmarks/ablation_ranking.py`: the full Table I experiment run twice on the same "
             "cached noisy meshes, remeshes and convex parts, once with `scores.ranking: paper` (ties to the lowest "
             "vertex index; every closed piece of the plane cut counts as 2π) and once with `scores.ranking: "
             "holdable` (the default: closed rings count only when they go round Z or are real handles, S¹ ties by "
             "slip margin, S² without balls that bend toward the hand, S² ties by S at r/2). Both count hops as "
             "the paper does (`scores.hop_distance: vertices`). Success rates with 95 % Wilson intervals, K "
             "samples per cell.", ""]
    tables = {name: success(frame) for name, frame in results.items()}
    merged = tables["paper"].merge(tables["holdable"], on=["object", "scale", "cage", "hand"],
                                   suffixes=("_paper", "_holdable"))
    lines += ["## Mean success over the 12 rows, per hand", "",
              "| cage | hand | paper ranking | holdable | change |", "|---|---|---|---|---|"]
    for (cage, hand), part in merged.groupby(["cage", "hand"], sort=False):
        p = part["sum_paper"].sum() / part["count_paper"].sum()
        h = part["sum_holdable"].sum() / part["count_holdable"].sum()
        lines.append(f"| {cage} | {HAND_TITLES.get(hand, hand)} | {100 * p:.1f} % | {100 * h:.1f} % | "
                     f"{100 * (h - p):+.1f} |")
    lines += ["", "## Every cell", "", "| object | scale | cage | hand | paper ranking | holdable |",
              "|---|---|---|---|---|---|"]
    for _, r in merged.iterrows():
        lines.append(f"| {r['object']} | {r['scale']:g} | {r['cage']} | {HAND_TITLES.get(r['hand'], r['hand'])} | "
                     f"{cell(r['sum_paper'], r['count_paper'])} | {cell(r['sum_holdable'], r['count_holdable'])} |")
    lines += ["", "## Where the chosen centres moved", "",
              "Samples (of K) whose best centre on the noisy mesh changed from the paper's ranking to `holdable`, "
              "and the median distance it moved (object units, R_b = 1).", "",
              "| object | scale | S² moved | S² distance | S¹ moved | S¹ distance |", "|---|---|---|---|---|---|"]
    for _, r in moves.iterrows():
        lines.append(f"| {r['object']} | {r['scale']:g} | {r['S2_moved']}/{r['S2_samples']} | "
                     f"{r['S2_distance']:.2f} | {r['S1_moved']}/{r['S1_samples']} | {r['S1_distance']:.2f} |")
    lines += ["", "## The curvature column and the hop count", "",
              "S/π of the best S² ball (mean ± sample std over K), counting a path's vertices as the paper writes "
              "(`vertices`, the default) or its edges (`edges`, this project before), beside the paper's.", "",
              "| object | scale | vertices, holdable | vertices, paper ranking | edges, holdable | edges, paper "
              "ranking | paper |", "|---|---|---|---|---|---|---|"]
    keys = list(curvature)
    first = curvature[keys[0]]
    for (obj, scale), _ in first.groupby(["object", "scale"], sort=False):
        cells = []
        for key in keys:
            values = curvature[key]
            values = values[(values["object"] == obj) & (values["scale"] == scale)]["sphere_score_pi"]
            cells.append(f"{values.mean():.2f} ± {values.std(ddof=1):.2f}")
        paper = paper_table[(paper_table["object"] == obj) & (paper_table["scale"] == scale)]
        reference = (f"{paper['sphere_score_pi_mean'].iloc[0]:.2f} ± {paper['sphere_score_pi_std'].iloc[0]:.2f}"
                     if len(paper) else "–")
        lines.append(f"| {obj} | {scale:g} | " + " | ".join(cells) + f" | {reference} |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    plot(merged, out.with_suffix(".png"))


def plot(merged: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    merged = merged.copy()
    merged["cell"] = merged["object"].str[:4] + " " + merged["scale"].map(lambda s: f"{s:g}")
    layout = [(cage, hand) for cage in ("S2", "S1")
              for hand in merged[merged["cage"] == cage]["hand"].drop_duplicates()]
    columns = max(sum(1 for c, _ in layout if c == cage) for cage in ("S2", "S1"))
    fig, axes = plt.subplots(2, columns, figsize=(3.6 * columns, 6.4), squeeze=False, sharey=True)
    for row, cage in enumerate(("S2", "S1")):
        hands = [h for c, h in layout if c == cage]
        for col in range(columns):
            ax = axes[row][col]
            if col >= len(hands):
                ax.axis("off")
                continue
            part = merged[(merged["cage"] == cage) & (merged["hand"] == hands[col])]
            x = np.arange(len(part))
            for offset, name, marker in ((-0.15, "paper", "o"), (0.15, "holdable", "s")):
                k, n = part[f"sum_{name}"].to_numpy(), part[f"count_{name}"].to_numpy()
                rate = k / n
                low, high = np.array([wilson_interval(int(a), int(b)) for a, b in zip(k, n)]).T
                ax.errorbar(x + offset, 100 * rate, yerr=[100 * np.maximum(rate - low, 0), 100 * np.maximum(high - rate, 0)], fmt=marker,
                            ms=4, capsize=2, lw=0.8, label=f"{name} ranking")
            ax.set_xticks(x, part["cell"], rotation=90, fontsize=7)
            ax.set_title(f"{cage}, {HAND_TITLES.get(hands[col], hands[col])}", fontsize=9)
            ax.set_ylim(-5, 105)
            if col == 0:
                ax.set_ylabel("success, % (95 % Wilson)")
            if row == 0 and col == 0:
                ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def main() -> None:
    args = ablation_parser(__doc__).parse_args()
    params, store, reports = Path(args.params), Path(args.store), Path(args.reports)
    results = {}
    with tempfile.TemporaryDirectory(prefix="geocage_ablation_") as scratch:
        for ranking in ("holdable", "paper"):
            target = reports if ranking == "holdable" else Path(scratch) / ranking
            run_pipeline(params, store, target, args.jobs, f"scores.ranking={ranking}")
            results[ranking] = pd.read_csv(target / "results.csv")
        for ranking in ("holdable", "paper"):
            run_pipeline(params, store, Path(scratch) / f"edges_{ranking}", args.jobs,
                         f"scores.ranking={ranking}", "scores.hop_distance=edges", until="scores")
    store = Store(store)
    curvature = {}
    for hops in ("vertices", "edges"):
        for ranking in ("holdable", "paper"):
            curvature[hops, ranking] = scores_table(params, store, f"scores.ranking={ranking}",
                                                    f"scores.hop_distance={hops}")
    moves = moved(curvature["vertices", "paper"], curvature["vertices", "holdable"])
    table = pd.read_csv(ROOT / "data" / "paper" / "table1.csv")
    write_report(results, curvature, moves, table, reports / "ranking_ablation")
    print(f"wrote {reports / 'ranking_ablation.md'} and .png")


if __name__ == "__main__":
    main()
