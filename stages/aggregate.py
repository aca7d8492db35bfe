"""aggregate: every score and verify result in one tidy table, and the paper's Table I from it.

Outputs (copied to ``reports/`` after a run):

* ``results.csv``: one row per object, scale, sample, hand and cage type, with the best
  sphere score and winding angle of that sample and scale (multiples of pi; beside them the
  largest paper-literal winding angle, ``winding_paper_pi``), whether the
  grasp passed, and the verifier's distances. Rows without a hand (only scores) have
  empty hand columns. Deterministic: no wall times (those go to ``timings.csv``).
* ``table1.csv`` / ``table1.tex``: the paper's layout: per object and scale the best
  curvature integral and winding value (mean and std over the K samples, in multiples of
  pi) and the success rate of every hand, with a 95 % Wilson interval in the CSV.
* ``success_by_scale.png`` and ``paper_comparison.png``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd

from geocage import recording

SOURCES = ("geocage/meshio.py",)
LIBRARIES = ("pandas", "matplotlib")
CAGES = ("S2", "S1")
HAND_ORDER = ("net", "hexapus", "two_finger", "schunk_sdh", "anthropomorphic")  # the paper's column order
RESULT_COLUMNS = ["object", "scale", "sample", "hand", "cage", "sphere_score_pi", "winding_pi",
                  "winding_paper_pi", "total_curvature_pi", "sphere_vertex", "circle_vertex", "genus", "passed",
                  "fell", "final_distance", "displacement",
                  "contact_steps", "steps", "decided_by"]


def wilson_interval(successes: int, trials: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion; (nan, nan) for no trials."""
    if trials == 0:
        return float("nan"), float("nan")
    p = successes / trials
    denom = 1 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def results_table(scores: list[dict], verifies: list[dict]) -> pd.DataFrame:
    """Tidy table from score summaries (object, sample, scale, ...) and verify results.

    scores : dicts with object, sample, scale, best_sphere_score_pi, best_winding_pi,
        total_curvature_pi, genus. verifies : dicts with object, sample, scale, hand,
        cage, passed, fell, final_distance, displacement, contact_steps, steps (simulated),
        decided_by (why the simulation stopped: floor, reach or end)."""
    by_task = {(s["object"], s["sample"], float(s["scale"])): s for s in scores}
    rows = []
    covered = set()
    for v in verifies:
        key = (v["object"], v["sample"], float(v["scale"]))
        covered.add(key)
        s = by_task.get(key, {})
        rows.append({"object": v["object"], "scale": float(v["scale"]), "sample": int(v["sample"]),
                     "hand": v["hand"], "cage": v["cage"],
                     "sphere_score_pi": s.get("best_sphere_score_pi"), "winding_pi": s.get("best_winding_pi"),
                     "winding_paper_pi": s.get("best_winding_paper_pi"),
                     "total_curvature_pi": s.get("total_curvature_pi"), "sphere_vertex": s.get("best_sphere_vertex"),
                     "circle_vertex": s.get("best_circle_vertex"), "genus": s.get("genus"),
                     "passed": bool(v["passed"]), "fell": bool(v.get("fell", False)),
                     "final_distance": v.get("final_distance"), "displacement": v.get("displacement"),
                     "contact_steps": v.get("contact_steps"), "steps": v.get("steps"),
                     "decided_by": v.get("decided_by", "end")})
    for key, s in by_task.items():
        if key not in covered:
            rows.append({"object": key[0], "scale": key[2], "sample": int(key[1]), "hand": "", "cage": "",
                         "sphere_score_pi": s.get("best_sphere_score_pi"), "winding_pi": s.get("best_winding_pi"),
                         "winding_paper_pi": s.get("best_winding_paper_pi"),
                         "total_curvature_pi": s.get("total_curvature_pi"), "sphere_vertex": s.get("best_sphere_vertex"),
                         "circle_vertex": s.get("best_circle_vertex"), "genus": s.get("genus")})
    table = pd.DataFrame(rows, columns=RESULT_COLUMNS)
    return table.sort_values(["object", "scale", "sample", "cage", "hand"], kind="stable").reset_index(drop=True)


def table1(results: pd.DataFrame, objects: list[str]) -> pd.DataFrame:
    """The paper's Table I layout: one row per object and scale (objects in the given order)."""
    rows = []
    hands = results[results["hand"] != ""][["hand", "cage"]].drop_duplicates()
    order = {h: i for i, h in enumerate(HAND_ORDER)}
    hand_columns = [(h, c) for c in CAGES
                    for h in sorted(hands[hands["cage"] == c]["hand"], key=lambda h: (order.get(h, 99), h))]
    for obj in objects:
        part = results[results["object"] == obj]
        for scale in sorted(part["scale"].unique()):
            cell = part[part["scale"] == scale]
            per_sample = cell.drop_duplicates("sample")
            row = {"object": obj, "scale": scale, "samples": int(per_sample["sample"].nunique())}
            for name, column in (("sphere_score_pi", "sphere_score_pi"), ("winding_pi", "winding_pi"),
                                 ("winding_paper_pi", "winding_paper_pi")):
                values = per_sample[column].astype(float)
                row[f"{name}_mean"] = float(values.mean())
                row[f"{name}_std"] = float(values.std(ddof=0)) if len(values) > 1 else 0.0
            for hand, cage in hand_columns:
                runs = cell[(cell["hand"] == hand) & (cell["cage"] == cage)]
                n, k = len(runs), int(runs["passed"].sum()) if len(runs) else 0
                low, high = wilson_interval(k, n)
                row[f"{hand}_{cage}"] = k / n if n else float("nan")
                row[f"{hand}_{cage}_n"] = n
                row[f"{hand}_{cage}_ci_low"] = low
                row[f"{hand}_{cage}_ci_high"] = high
            rows.append(row)
    return pd.DataFrame(rows)


def _hand_columns(table: pd.DataFrame, cage: str) -> list[str]:
    return [c for c in table.columns if c.endswith(f"_{cage}") and not c.startswith(("sphere", "winding"))]


HAND_TITLES = {"net": "Net of points", "hexapus": "Hexapus hand", "two_finger": "2-finger hand",
               "schunk_sdh": "Schunk hand", "anthropomorphic": "Anthropomorphic hand"}


def _title(column: str) -> str:
    return HAND_TITLES.get(column.rsplit("_", 1)[0], column.rsplit("_", 1)[0])


def _latex_escape(text: str) -> str:
    return text.replace("_", r"\_").replace("%", r"\%").replace("&", r"\&")


def table1_latex(table: pd.DataFrame, decimals: int = 2) -> str:
    """Table I as a booktabs tabular (needs \\usepackage{booktabs})."""
    s2, s1 = _hand_columns(table, "S2"), _hand_columns(table, "S1")
    spec = "ll" + "r" * (2 + len(s2) + len(s1))
    header_top = (r" & & \multicolumn{" + str(1 + len(s2)) + r"}{c}{Sphere caging ($\mathbb{S}^2$)} & "
                  r"\multicolumn{" + str(1 + len(s1)) + r"}{c}{Circle caging ($\mathbb{S}^1$)} \\")
    columns = ["Object", "Scale", r"Curvature integral, $\pi$"] + [_title(c) for c in s2] + \
        [r"Winding value, $\pi$"] + [_title(c) for c in s1]
    lines = [r"\begin{tabular}{" + spec + "}", r"\toprule", header_top,
             r"\cmidrule(lr){3-" + str(3 + len(s2)) + r"}\cmidrule(lr){" + str(4 + len(s2)) + "-" +
             str(4 + len(s2) + len(s1)) + "}",
             " & ".join(columns) + r" \\", r"\midrule"]
    fmt = f"{{:.{decimals}f}}"
    for _, row in table.iterrows():
        cells = [_latex_escape(str(row["object"]).capitalize()), f"{row['scale']:g}",
                 f"${fmt.format(row['sphere_score_pi_mean'])} \\pm {fmt.format(row['sphere_score_pi_std'])}$"]
        cells += [_percent(row[c]) for c in s2]
        cells += [f"${fmt.format(row['winding_pi_mean'])} \\pm {fmt.format(row['winding_pi_std'])}$"]
        cells += [_percent(row[c]) for c in s1]
        lines.append(" & ".join(cells) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(lines) + "\n"


def _percent(value) -> str:
    return "--" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{100 * value:.0f}\\%"


def table1_text(table: pd.DataFrame) -> str:
    """Table I for the terminal."""
    s2, s1 = _hand_columns(table, "S2"), _hand_columns(table, "S1")
    header = ["object", "scale", "S/pi"] + s2 + ["W/pi"] + s1
    rows = []
    for _, row in table.iterrows():
        rows.append([str(row["object"]), f"{row['scale']:g}",
                     f"{row['sphere_score_pi_mean']:.2f}±{row['sphere_score_pi_std']:.2f}"]
                    + [_plain_percent(row[c]) for c in s2]
                    + [f"{row['winding_pi_mean']:.2f}±{row['winding_pi_std']:.2f}"]
                    + [_plain_percent(row[c]) for c in s1])
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)]
    out = ["  ".join(h.ljust(w) for h, w in zip(header, widths))]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(out)


def _plain_percent(value) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{100 * value:.0f}%"


def comparison_markdown(table: pd.DataFrame, paper: pd.DataFrame) -> str:
    """This project's Table I next to the paper's, cell by cell, as a markdown table."""
    merged = table.merge(paper, on=["object", "scale"], how="left", suffixes=("", "_paper"))
    hands = [c for c in _hand_columns(table, "S2") + _hand_columns(table, "S1") if c in paper.columns]
    header = ["object", "scale", "S/π ours", "S/π paper", "W/π ours", "W/π ours, paper-literal", "W/π paper"]
    for column in hands:
        header += [f"{column} ours", f"{column} paper"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for _, row in merged.iterrows():
        cells = [str(row["object"]), f"{row['scale']:g}",
                 f"{row['sphere_score_pi_mean']:.2f} ± {row['sphere_score_pi_std']:.2f}",
                 _paper_cell(row, "sphere_score_pi"),
                 f"{row['winding_pi_mean']:.2f} ± {row['winding_pi_std']:.2f}",
                 f"{row['winding_paper_pi_mean']:.2f} ± {row['winding_paper_pi_std']:.2f}",
                 _paper_cell(row, "winding_pi")]
        for column in hands:
            cells += [_plain_percent(row[column]), _plain_percent(row[f"{column}_paper"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _paper_cell(row, name: str) -> str:
    mean = row.get(f"{name}_mean_paper")
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "-"
    return f"{mean:.2f} ± {row[f'{name}_std_paper']:.2f}"


def plot_success_by_scale(table: pd.DataFrame, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    objects = list(dict.fromkeys(table["object"]))
    fig, axes = plt.subplots(2, max(1, len(objects)), figsize=(3.2 * max(1, len(objects)), 5.6),
                             squeeze=False, sharey=True)
    for col, obj in enumerate(objects):
        part = table[table["object"] == obj]
        for row, cage in enumerate(CAGES):
            ax = axes[row][col]
            for column in _hand_columns(table, cage):
                ax.plot(part["scale"], 100 * part[column], marker="o", label=_title(column))
            ax.set_title(f"{obj}, {'sphere' if cage == 'S2' else 'circle'} caging", fontsize=9)
            ax.set_xlabel("scale")
            ax.set_ylim(-5, 105)
            if col == 0:
                ax.set_ylabel("success rate, %")
            if col == len(objects) - 1 and _hand_columns(table, cage):
                ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def plot_paper_comparison(table: pd.DataFrame, paper: pd.DataFrame, path) -> None:
    """Scatter of this project's Table I cells against the paper's, for every shared cell."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    merged = table.merge(paper, on=["object", "scale"], suffixes=("", "_paper"))
    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    for ax, (column, title) in zip(axes[:2], (("sphere_score_pi_mean", "curvature integral, π"),
                                              ("winding_pi_mean", "winding value, π"))):
        ax.scatter(merged[f"{column}_paper"], merged[column])
        for _, row in merged.iterrows():
            ax.annotate(f"{row['object'][:4]} {row['scale']:g}", (row[f"{column}_paper"], row[column]), fontsize=7)
        lims = [min(merged[f"{column}_paper"].min(), merged[column].min()) - 0.3,
                max(merged[f"{column}_paper"].max(), merged[column].max()) + 0.3] if len(merged) else [0, 1]
        ax.plot(lims, lims, color="grey", lw=0.8)
        ax.set_xlabel(f"paper: {title}")
        ax.set_ylabel(f"this project: {title}")
    ax = axes[2]
    for cage, marker in (("S2", "o"), ("S1", "s")):
        for column in _hand_columns(table, cage):
            if f"{column}_paper" in merged:
                ax.scatter(100 * merged[f"{column}_paper"], 100 * merged[column], marker=marker, label=column)
    ax.plot([0, 100], [0, 100], color="grey", lw=0.8)
    ax.set_xlabel("paper: success rate, %")
    ax.set_ylabel("this project: success rate, %")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def run(ctx) -> dict:
    scores, verifies, timings = [], [], []
    for name, folder in sorted(ctx.inputs.items()):
        meta = json.loads((folder / "meta.json").read_text())
        timings.append({**{k: meta["label"].get(k) for k in ("object", "scale", "sample", "hand", "cage")},
                        "stage": meta["stage"], "wall_time_s": round(meta["wall_time"], 4)})
        if meta["stage"] == "scores":
            scores.append({**meta["label"], **meta["summary"]})
        elif meta["stage"] == "verify":
            verifies.append(json.loads((folder / "result.json").read_text()))
    results = results_table(scores, verifies)
    objects = ctx.params["objects"]
    table = table1(results, objects)
    results.to_csv(ctx.out / "results.csv", index=False, float_format="%.6g")
    pd.DataFrame(timings).to_csv(ctx.out / "timings.csv", index=False)
    table.to_csv(ctx.out / "table1.csv", index=False, float_format="%.6g")
    (ctx.out / "table1.tex").write_text(table1_latex(table, ctx.params["decimals"]))
    text = table1_text(table)
    (ctx.out / "table1.txt").write_text(text + "\n")
    paper = pd.read_csv(ctx.context["paper_table"])
    (ctx.out / "table1_vs_paper.md").write_text(comparison_markdown(table, paper))
    recording.log_text(ctx.rec, "aggregate/table1", "```\n" + text + "\n```")
    plots = {"success_by_scale.png": lambda path: plot_success_by_scale(table, path),
             "paper_comparison.png": lambda path: plot_paper_comparison(table, paper, path)}
    for image, plot in plots.items():
        try:  # a plot that cannot be drawn is a warning: the tables above are the results
            plot(ctx.out / image)
        except Exception as exc:  # noqa: BLE001 - matplotlib backends fail in many ways
            (ctx.out / image).unlink(missing_ok=True)
            ctx.warn(f"{image} was not drawn: {type(exc).__name__}: {exc}")
            continue
        ctx.rec.log(f"aggregate/{image[:-4]}", recording.rr.EncodedImage(path=ctx.out / image))
    return {"rows": int(len(results)), "cells": int(len(table)), "verify_results": len(verifies)}
