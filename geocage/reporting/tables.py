"""The report tables and plots: results.csv, the paper's Table I (CSV, LaTeX, text, and the
LaTeX compiled to a PNG), the comparison with the paper, and two figures. Functions of the
verify and scores results: the tables come back as data frames and text, the plots and
the rendered table are written to the path given; ``stages/aggregate.py`` is the runner
that writes them.

Conventions, stated once: scores are in multiples of π; "±" is the *sample* standard
deviation over the K noisy samples (ddof = 1, 0 when K = 1); success intervals are 95 %
Wilson score intervals (``scipy.stats.binomtest(...).proportion_ci("wilson")``).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

CAGES = ("S2", "S1")
# the paper's column order, then the URDF grippers of data/hands (other hands: by name, after these)
HAND_ORDER = ("net", "hexapus", "two_finger", "schunk_sdh", "anthropomorphic", "pr2_gripper", "panda_hand",
              "xarm_gripper")
HAND_TITLES = {"net": "Net of points", "hexapus": "Hexapus hand", "two_finger": "2-finger hand",
               "schunk_sdh": "Schunk hand", "anthropomorphic": "Anthropomorphic hand",
               "pr2_gripper": "PR2 gripper", "panda_hand": "Panda hand", "xarm_gripper": "xArm gripper"}
SHORT_TITLES = {"net": "Net", "hexapus": "Hexapus", "two_finger": "2-finger", "schunk_sdh": "SDH",
                "anthropomorphic": "Anthr.", "pr2_gripper": "PR2", "panda_hand": "Panda", "xarm_gripper": "xArm"}
RESULT_COLUMNS = ["object", "scale", "sample", "hand", "cage", "ranking", "rank", "sphere_score_pi", "winding_pi",
                  "winding_paper_pi", "total_curvature_pi", "sphere_vertex", "circle_vertex", "genus", "passed",
                  "fell", "final_distance", "displacement", "contact_steps", "steps", "decided_by",
                  "verify_key", "entity"]
STD_DDOF = 1  # sample standard deviation


def wilson_interval(successes: int, trials: int) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion (scipy); (nan, nan) for no trials."""
    if trials == 0:
        return float("nan"), float("nan")
    from scipy.stats import binomtest

    interval = binomtest(int(successes), int(trials)).proportion_ci(confidence_level=0.95, method="wilson")
    return float(interval.low), float(interval.high)


def rates(frame: pd.DataFrame, by: list[str], column: str) -> pd.DataFrame:
    """Per group of ``by``: ``passes`` (rows where bool ``column`` holds), ``n`` (rows), ``rate``
    and its 95 % Wilson interval ``low``, ``high``."""
    out = frame.groupby(by, sort=False)[column].agg(passes="sum", n="size").reset_index()
    out["passes"] = out["passes"].astype(int)
    out["rate"] = out["passes"] / out["n"]
    bounds = [wilson_interval(k, n) for k, n in zip(out["passes"], out["n"])]
    out["low"], out["high"] = [b[0] for b in bounds], [b[1] for b in bounds]
    return out


def sample_std(values) -> float:
    """Standard deviation over samples with ddof = 1 (0 for a single sample)."""
    values = np.asarray(values, dtype=float)
    return float(values.std(ddof=STD_DDOF)) if len(values) > 1 else 0.0


def results_table(scores: list[dict], verifies: list[dict]) -> pd.DataFrame:
    """Tidy table from score summaries (object, sample, scale, ...) and verify results.

    scores : dicts with object, sample, scale, best_sphere_score_pi, best_winding_pi,
        best_winding_paper_pi, total_curvature_pi, genus. verifies : dicts with object,
        sample, scale, hand, cage, passed, fell, final_distance, displacement,
        contact_steps, steps (simulated), decided_by (why the simulation stopped: floor,
        reach or end) and, to follow a row back, verify_key (the artefact folder
        data/derived/verify/<key>/) and entity (its path in the object's recording); ``ranking``
        and ``rank``: whose centre the grasp is at (synthesize.rankings / candidates)."""
    by_task = {(s["object"], s["sample"], float(s["scale"])): s for s in scores}
    rows = []
    covered = set()

    def score_columns(s: dict) -> dict:
        return {"sphere_score_pi": s.get("best_sphere_score_pi"), "winding_pi": s.get("best_winding_pi"),
                "winding_paper_pi": s.get("best_winding_paper_pi"), "total_curvature_pi": s.get("total_curvature_pi"),
                "sphere_vertex": s.get("best_sphere_vertex"), "circle_vertex": s.get("best_circle_vertex"),
                "genus": s.get("genus")}

    for v in verifies:
        key = (v["object"], v["sample"], float(v["scale"]))
        covered.add(key)
        rows.append({"object": v["object"], "scale": float(v["scale"]), "sample": int(v["sample"]),
                     "hand": v["hand"], "cage": v["cage"], "ranking": v.get("ranking", ""), "rank": v.get("rank", 1),
                     **score_columns(by_task.get(key, {})),
                     "passed": bool(v["passed"]), "fell": bool(v.get("fell", False)),
                     "final_distance": v.get("final_distance"), "displacement": v.get("displacement"),
                     "contact_steps": v.get("contact_steps"), "steps": v.get("steps"),
                     "decided_by": v.get("decided_by", "end"), "verify_key": v.get("verify_key", ""),
                     "entity": v.get("entity", "")})
    for key, s in by_task.items():
        if key not in covered:
            rows.append({"object": key[0], "scale": key[2], "sample": int(key[1]), "hand": "", "cage": "",
                         "ranking": s.get("ranking", ""), "rank": None, **score_columns(s), "verify_key": "",
                         "entity": s.get("entity", "")})
    table = pd.DataFrame(rows, columns=RESULT_COLUMNS)
    return table.sort_values(["object", "scale", "sample", "cage", "hand", "ranking", "rank"],
                             kind="stable").reset_index(drop=True)


def table1(results: pd.DataFrame, objects: list[str]) -> pd.DataFrame:
    """The paper's Table I layout: one row per object and scale (objects in the given order);
    mean and sample std (ddof = 1) of the scores, success rate, n and Wilson interval per hand."""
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
            for name in ("sphere_score_pi", "winding_pi", "winding_paper_pi"):
                values = per_sample[name].astype(float)
                row[f"{name}_mean"] = float(values.mean())
                row[f"{name}_std"] = sample_std(values)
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


def hand_columns(table: pd.DataFrame, cage: str) -> list[str]:
    """The success-rate columns of one cage type, in the paper's order."""
    return [c for c in table.columns if c.endswith(f"_{cage}") and not c.startswith(("sphere", "winding"))]


def hand_of(column: str) -> str:
    return column.rsplit("_", 1)[0]


def title(column: str) -> str:
    return HAND_TITLES.get(hand_of(column), hand_of(column))


def _latex_escape(text: str) -> str:
    return text.replace("_", r"\_").replace("%", r"\%").replace("&", r"\&")


LATEX_PREAMBLE = r"""% Table I of this project. Needs in the preamble:
%   \usepackage{booktabs}
%   \usepackage{siunitx}
% (\sisetup{} is set inside the table; nothing else is changed.)
"""


def table1_latex(table: pd.DataFrame, decimals: int = 2, *, samples: int | None = None,
                 sigma: float | None = None, label: str = "tab:table1") -> str:
    """Table I as a complete ``table*`` for a two-column paper: the sphere-caging half
    above the circle-caging half (each a booktabs ``tabular`` with siunitx ``S``
    columns, numbers aligned on the decimal point), a caption that says what K, σ and
    "±" are, and a ``\\label``. Needs ``booktabs`` and ``siunitx``."""
    k_text = f"$K = {samples}$" if samples else "$K$"
    sigma_text = f"$\\sigma = {sigma:g}\\,R_b$" if sigma is not None else "uniform noise"
    caption = (f"Caging scores and success rates over {k_text} noisy samples per object and scale "
               f"({sigma_text}, $R_b$ the bounding radius). Curvature integral $S$ and winding value $W$ in "
               r"multiples of $\pi$, mean $\pm$ sample standard deviation over the samples ($K-1$ in the "
               r"denominator; no $\pm$ where it rounds to 0). Success rates in \%, each over the $K$ grasps of its "
               r"cell; their 95\,\% Wilson intervals are in \texttt{table1.csv}. $W_{\mathrm{lit}}$: the paper's "
               r"winding formula taken literally, without our special case for a closed ring.")
    blocks = []
    number = f"S[table-format=-1.{decimals}(1.{decimals})]"
    halves = (("S2", ["sphere_score_pi"], ["$S/\\pi$"], r"Sphere caging ($S^2$): curvature integral $S$"),
              ("S1", ["winding_pi", "winding_paper_pi"], ["$W/\\pi$", "$W_{\\mathrm{lit}}/\\pi$"],
               r"Circle caging ($S^1$): winding value $W$"))
    for cage, scores, score_heads, heading in halves:
        hands = hand_columns(table, cage)
        spec = "ll " + " ".join([number] * len(scores)) + " S[table-format=3.0]" * len(hands)
        head = ["Object", "Scale"] + [f"{{{h}}}" for h in score_heads] + \
            [f"{{{_latex_escape(SHORT_TITLES.get(hand_of(c), hand_of(c)))}}}" for c in hands]
        width = 2 + len(scores) + len(hands)
        lines = [r"\begin{tabular}{" + spec + "}", r"\toprule",
                 r"\multicolumn{" + str(width) + r"}{l}{" + heading + r"} \\",
                 r"\midrule", " & ".join(head) + r" \\",
                 r"& & \multicolumn{" + str(len(scores)) + r"}{c}{mean $\pm$ std} & \multicolumn{"
                 + str(len(hands)) + r"}{c}{success, \%} \\" if hands else "", r"\midrule"]
        lines = [line for line in lines if line]
        previous = None
        for _, row in table.iterrows():
            name = str(row["object"]).capitalize()
            cells = [_latex_escape(name) if name != previous else "", f"{row['scale']:g}"]
            cells += [f"{row[f'{score}_mean']:.{decimals}f} +- {row[f'{score}_std']:.{decimals}f}" for score in scores]
            cells += [_latex_percent(row[c]) for c in hands]
            if previous is not None and name != previous:
                lines.append(r"\addlinespace")
            previous = name
            lines.append(" & ".join(cells) + r" \\")
        lines += [r"\bottomrule", r"\end{tabular}"]
        blocks.append("\n".join(lines))
    body = ("\n\n\\medskip\n\n".join(blocks))
    return (LATEX_PREAMBLE + r"\begin{table*}[t]" + "\n" + r"\centering" + "\n" + r"\small" + "\n"
            + r"\sisetup{detect-all, uncertainty-mode = separate}" + "\n"
            + r"\caption{" + caption + "}\n" + r"\label{" + label + "}\n" + body + "\n" + r"\end{table*}" + "\n")


def _latex_percent(value) -> str:
    return "{--}" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{100 * value:.0f}"


def table1_text(table: pd.DataFrame) -> str:
    """Table I for the terminal (± is the sample std)."""
    s2, s1 = hand_columns(table, "S2"), hand_columns(table, "S1")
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
    hands = [c for c in hand_columns(table, "S2") + hand_columns(table, "S1") if c in paper.columns]
    header = ["object", "scale", "S/π ours", "S/π paper", "W/π ours", "W/π ours, paper-literal", "W/π paper"]
    for column in hands:
        header += [f"{column} ours", f"{column} paper"]
    lines = ["± is the sample standard deviation over the K samples (ddof = 1).", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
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


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


HAND_COLOURS = {"net": "#4d4d4d", "hexapus": "#1b9e77", "two_finger": "#1b9e77", "schunk_sdh": "#d95f02",
                "anthropomorphic": "#7570b3", "pr2_gripper": "#e7298a", "panda_hand": "#66a61e",
                "xarm_gripper": "#a6761d"}
PAPER_LABEL = "paper (hollow marker beside ours)"
HAND_MARKERS = {"net": "o", "hexapus": "s", "two_finger": "s", "schunk_sdh": "D", "anthropomorphic": "^",
                "pr2_gripper": "v", "panda_hand": "P", "xarm_gripper": "X"}


def plot_success_by_scale(table: pd.DataFrame, path, paper: pd.DataFrame | None = None) -> None:
    """Small multiples, one panel per object (columns) and cage (rows): per hand the
    success rate at each scale as a point with its 95 % Wilson interval, the hands side
    by side at each (categorical) scale, and the paper's value as a hollow marker beside
    ours; n per point in the legend."""
    plt = _pyplot()
    objects = list(dict.fromkeys(table["object"]))
    merged = table.merge(paper, on=["object", "scale"], how="left", suffixes=("", "_paper")) \
        if paper is not None else table
    fig, axes = plt.subplots(2, max(1, len(objects)), figsize=(3.0 * max(1, len(objects)) + 0.6, 6.0),
                             squeeze=False, sharey=True)
    handles: dict[str, object] = {}
    for col, obj in enumerate(objects):
        part = merged[merged["object"] == obj].sort_values("scale")
        scales = [f"{s:g}" for s in part["scale"]]
        x = np.arange(len(scales))
        for row, cage in enumerate(CAGES):
            ax = axes[row][col]
            columns = hand_columns(table, cage)
            width = 0.8 / max(1, len(columns))
            for i, column in enumerate(columns):
                hand = hand_of(column)
                offset = (i - (len(columns) - 1) / 2) * width
                rate = 100 * part[column].to_numpy(float)
                low = 100 * part[f"{column}_ci_low"].to_numpy(float)
                high = 100 * part[f"{column}_ci_high"].to_numpy(float)
                n = int(part[f"{column}_n"].max()) if len(part) else 0
                line = ax.errorbar(x + offset - width * 0.18, rate, yerr=[rate - low, high - rate], fmt=HAND_MARKERS.get(hand, "o"),
                                   ms=4.5, color=HAND_COLOURS.get(hand, None), ecolor=HAND_COLOURS.get(hand, None),
                                   elinewidth=0.9, capsize=2, lw=0)
                handles.setdefault(f"{title(column)} (n = {n} per point)", line)
                if f"{column}_paper" in part:
                    ref = 100 * part[f"{column}_paper"].to_numpy(float)
                    ax.scatter(x + offset + width * 0.18, ref, marker=HAND_MARKERS.get(hand, "o"), s=22,
                               facecolors="none", edgecolors=HAND_COLOURS.get(hand, "black"), lw=0.9)
                    if PAPER_LABEL not in handles:  # one legend entry for every hollow marker
                        handles[PAPER_LABEL] = ax.scatter([], [], marker="o", s=22, facecolors="none",
                                                          edgecolors="black")
            ax.set_xticks(x, scales)
            ax.set_xlim(-0.6, len(scales) - 0.4)
            ax.set_ylim(-5, 105)
            ax.grid(axis="y", color="0.9", lw=0.6)
            ax.set_title(f"{obj}, {'sphere ($S^2$)' if cage == 'S2' else 'circle ($S^1$)'}", fontsize=9)
            if row == 1:
                ax.set_xlabel("scale")
            if col == 0:
                ax.set_ylabel("success rate, %")
    fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=3, fontsize=7.5, frameon=False)
    fig.suptitle("Success by scale: ours with 95 % Wilson intervals, the paper's hollow", fontsize=10)
    fig.tight_layout(rect=(0, 0.08, 1, 0.96))
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def plot_paper_comparison(table: pd.DataFrame, paper: pd.DataFrame, path) -> None:
    """Ours against the paper's: per cell the curvature integral and the paper-literal
    winding value (mean ± sample std over samples; one marker per object, no point
    labels), and per hand and cage the success rate over all cells (ours with its 95 %
    Wilson interval, the paper's hollow). Cell-by-cell success rates are in
    :func:`plot_success_by_scale`."""
    plt = _pyplot()
    merged = table.merge(paper, on=["object", "scale"], suffixes=("", "_paper"))
    objects = list(dict.fromkeys(merged["object"]))
    object_markers = dict(zip(objects, "osD^vP*X"))
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.4))
    panels = (("sphere_score_pi", "sphere_score_pi", "curvature integral S, π"),
              ("winding_paper_pi", "winding_pi", "winding value W, π (ours paper-literal)"))
    for ax, (ours, theirs, name) in zip(axes[:2], panels):
        for obj in objects:
            part = merged[merged["object"] == obj]
            ax.errorbar(part[f"{theirs}_mean_paper"] if f"{theirs}_mean_paper" in part else part[f"{theirs}_mean"],
                        part[f"{ours}_mean"], yerr=part[f"{ours}_std"],
                        xerr=part.get(f"{theirs}_std_paper"), fmt=object_markers[obj], ms=5, capsize=2, lw=0,
                        elinewidth=0.8, label=obj)
        values = np.concatenate([merged[f"{ours}_mean"].to_numpy(float),
                                 merged[f"{theirs}_mean_paper"].to_numpy(float)
                                 if f"{theirs}_mean_paper" in merged else np.array([])])
        values = values[np.isfinite(values)]
        low, high = (values.min(), values.max()) if len(values) else (0.0, 1.0)
        pad = max(0.1, 0.08 * (high - low))
        ax.plot([low - pad, high + pad], [low - pad, high + pad], color="grey", lw=0.8)
        ax.set_xlim(low - pad, high + pad)
        ax.set_ylim(low - pad, high + pad)
        ax.set_xlabel(f"paper: {name.split(' (')[0]}")
        ax.set_ylabel(f"this project: {name}")
        ax.legend(fontsize=7, title="object", title_fontsize=7)
    ax = axes[2]  # per hand and cage, the 12 rows pooled: ours with its Wilson interval, against the paper's
    ticks = []
    for cage in CAGES:
        for column in hand_columns(table, cage):
            if f"{column}_paper" not in merged:
                continue
            hand = hand_of(column)
            n = merged[f"{column}_n"].to_numpy(int)
            k = int(np.round((merged[column].to_numpy(float) * n).sum()))
            low, high = wilson_interval(k, int(n.sum()))
            ours, theirs = 100 * k / max(1, n.sum()), 100 * float(merged[f"{column}_paper"].mean())
            y = len(ticks)
            ax.errorbar([ours], [y], xerr=[[ours - 100 * low], [100 * high - ours]], fmt=HAND_MARKERS.get(hand, "o"),
                        color=HAND_COLOURS.get(hand), ms=6, capsize=3, lw=0, elinewidth=1.2,
                        label="ours, 95 % Wilson" if not ticks else None)
            ax.scatter([theirs], [y], marker=HAND_MARKERS.get(hand, "o"), s=46, facecolors="none",
                       edgecolors=HAND_COLOURS.get(hand, "black"), lw=1.2, label="paper" if not ticks else None)
            ticks.append(f"{SHORT_TITLES.get(hand, hand)} {cage} (n = {int(n.sum())})")
    ax.set_yticks(range(len(ticks)), ticks, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlim(-3, 103)
    ax.grid(axis="x", color="0.9", lw=0.6)
    ax.set_xlabel("success rate over all cells, %")
    if ticks:
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


LATEX_DOCUMENT = r"""\documentclass[twocolumn]{article}
\usepackage{booktabs}
\usepackage{siunitx}
\pagestyle{empty}
\begin{document}
\null
\input{table1.tex}
\end{document}
"""


class LatexUnavailable(RuntimeError):
    """pdflatex or pdftoppm is not installed; the message says what to install."""


def render_latex_table(tex: str, png_path, dpi: int = 130) -> str:
    """Compile ``tex`` (a ``table*``) inside a two-column ``article`` with real pdflatex,
    render the page that holds it with pdftoppm and crop it to the table; returns the
    LaTeX log. Raises LatexUnavailable without the tools, RuntimeError when pdflatex
    fails or the table does not fit the page (an overfull box)."""
    import shutil
    import subprocess
    import tempfile
    from pathlib import Path

    missing = [tool for tool in ("pdflatex", "pdftoppm") if shutil.which(tool) is None]
    if missing:
        raise LatexUnavailable(f"{' and '.join(missing)} not installed (Debian/Ubuntu: sudo apt-get install "
                               "texlive-latex-base texlive-latex-recommended texlive-science poppler-utils)")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "table1.tex").write_text(tex)
        (folder / "doc.tex").write_text(LATEX_DOCUMENT)
        done = subprocess.run(["pdflatex", "-interaction=nonstopmode", "-halt-on-error", "doc.tex"], cwd=folder,
                              capture_output=True, text=True, timeout=300)
        log = (folder / "doc.log").read_text(errors="replace") if (folder / "doc.log").is_file() else done.stdout
        if done.returncode != 0:
            errors = [line for line in log.splitlines() if line.startswith("!")]
            raise RuntimeError(f"pdflatex failed on table1.tex: {'; '.join(errors[:3]) or done.stdout[-300:]}")
        if "Overfull \\hbox" in log:
            raise RuntimeError("table1.tex does not fit a two-column page: pdflatex reports an overfull box")
        done = subprocess.run(["pdftoppm", "-png", "-r", str(dpi), "-f", "2", "-l", "2", "-singlefile", "doc.pdf",
                               "page"], cwd=folder, capture_output=True, text=True, timeout=120)
        if done.returncode != 0:
            raise RuntimeError(f"pdftoppm failed: {done.stderr.strip()[-300:]}")
        _crop_to_content(folder / "page.png", Path(png_path))
    return log


def _crop_to_content(source, target, margin: int = 12) -> None:
    """Crop a rendered page to its non-white pixels plus a margin."""
    from PIL import Image

    with Image.open(source) as page:
        grey = np.asarray(page.convert("L"))
    rows, cols = np.nonzero(grey < 250)
    if len(rows) == 0:
        raise RuntimeError("the rendered page is empty")
    top, bottom = max(0, rows.min() - margin), min(grey.shape[0], rows.max() + margin + 1)
    left, right = max(0, cols.min() - margin), min(grey.shape[1], cols.max() + margin + 1)
    Image.fromarray(grey[top:bottom, left:right]).save(target, optimize=True)
