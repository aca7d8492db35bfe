"""The shake-sensitivity report: ``REPORTS/shake_sensitivity.md`` and ``.png`` from the sweep's CSV.

    python -m geocage.reporting.sensitivity_report [REPORTS/shake_sensitivity]

Reads ``verdicts.csv`` and ``sweep.json`` (written by ``benchmarks/shake_sensitivity.py``)
and the paper's ``data/paper/table1.csv``; every figure of the report is computed here
from them (:mod:`geocage.reporting.sensitivity`), so rerunning gives the same bytes.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from geocage.reporting import sensitivity as sens
from geocage.reporting.replicates import _percent as share
from geocage.reporting.stats import p_text
from geocage.reporting.tables import HAND_COLOURS, HAND_MARKERS, _pyplot

PAPER_TABLE = Path(__file__).resolve().parents[2] / "data" / "paper" / "table1.csv"  # as geocage.reporting.report's
PARAMETER_TITLES = {"angle": "rotation per motion", "angular_speed": "angular speed",
                    "distance_threshold": "success distance"}
UNITS = {"angle": "°", "angular_speed": " rad/s", "distance_threshold": " mm"}
HAND_ORDER = ("net", "hexapus", "two_finger", "schunk_sdh", "anthropomorphic")


@dataclass
class SweepData:
    """What the report is made of."""

    folder: Path
    verdicts: pd.DataFrame
    info: dict
    variants: list[sens.Variant]
    axes: dict[str, list[tuple[float, str]]]
    paper: pd.DataFrame
    success: pd.DataFrame
    cells: pd.DataFrame


def load(folder: Path, paper_table: Path = PAPER_TABLE) -> SweepData:
    """The sweep in ``folder`` (verdicts.csv, sweep.json) with its tables computed."""
    folder = Path(folder)
    for name in ("verdicts.csv", "sweep.json"):
        if not (folder / name).is_file():
            raise FileNotFoundError(f"{folder / name}: missing; run benchmarks/shake_sensitivity.py first")
    verdicts = pd.read_csv(folder / "verdicts.csv")
    verdicts["scale"] = verdicts["scale"].astype(float)
    info = json.loads((folder / "sweep.json").read_text())
    variants = [sens.Variant(v["name"], v["parameter"], float(v["value"]), tuple(v["overrides"]), v["derived_from"])
                for v in info["variants"]]
    missing = sorted({v.name for v in variants} - set(verdicts["variant"]))
    if missing:
        raise ValueError(f"{folder / 'verdicts.csv'}: no rows for the variants {missing}")
    paper = pd.read_csv(paper_table)
    return SweepData(folder, verdicts, info, variants, sens.sweep_axes(variants, info["base"]), paper,
                     sens.success_table(verdicts), sens.cell_status(verdicts, paper))


def _value(parameter: str, value: float) -> str:
    if parameter == "angular_speed":
        ratio = value / math.pi
        shown = {0.5: "π/2", 1.0: "π"}.get(round(ratio, 9), f"{ratio:g}π")
        return f"{shown}{UNITS[parameter]}"
    return f"{value:g}{UNITS[parameter]}"


def _percent(x: float) -> str:
    return f"{100 * x:.0f} %"


def _hand_cages(data: SweepData) -> list[tuple[str, str]]:
    present = data.success[["hand", "cage"]].drop_duplicates()
    pairs = [tuple(r) for r in present.itertuples(index=False)]
    return sorted(pairs, key=lambda hc: (hc[1] != "S2", HAND_ORDER.index(hc[0]) if hc[0] in HAND_ORDER else 99, hc[0]))


def _paper_mean(data: SweepData, hand: str, cage: str) -> float:
    column = f"{hand}_{cage}"
    if column not in data.paper.columns:
        return float("nan")
    cells = data.cells[(data.cells["variant"] == "base") & (data.cells["hand"] == hand) & (data.cells["cage"] == cage)]
    return float(cells["paper"].sum() / cells["paper_n"].sum()) if len(cells) else float("nan")


def success_section(data: SweepData, parameter: str) -> str:
    """Mean success per hand and cage at each value of one parameter, with the Wilson interval."""
    axis = data.axes[parameter]
    head = "| hand | cage | paper | " + " | ".join(
        _value(parameter, v) + (" (params)" if name == "base" else "") for v, name in axis) + " |"
    lines = [head, "|" + "---|" * (3 + len(axis))]
    table = data.success.set_index(["variant", "hand", "cage"])
    for hand, cage in _hand_cages(data):
        cells = []
        for _, name in axis:
            r = table.loc[(name, hand, cage)]
            cells.append(f"{_percent(r['rate'])} ({100 * r['low']:.0f}–{100 * r['high']:.0f})")
        lines.append(f"| {hand} | {cage} | {_percent(_paper_mean(data, hand, cage))} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def cells_section(data: SweepData) -> str:
    """Per variant: the cells at or above the paper's rate, those Fisher's test separates, and how
    many cells flip against the params' run."""
    lines = ["| variant | cells ≥ paper | p < 0.05 below / above | after BH below / above "
             "| flips against the params' run |",
             "|---|---|---|---|---|"]
    points = [("params", 0.0, "base")] + [(parameter, value, name) for parameter, axis in data.axes.items()
                                         for value, name in axis if name != "base"]
    for parameter, value, name in points:
        cells = data.cells[data.cells["variant"] == name]
        below, above = _directions(cells[cells["p"] < 0.05]), _directions(cells[cells["q"] < 0.05])
        flipped = "–" if name == "base" else str(len(sens.flips(data.cells, name)))
        shown = "the params' run" if name == "base" else f"{PARAMETER_TITLES[parameter]} {_value(parameter, value)}"
        lines.append(f"| {shown} | {int(cells['at_least_paper'].sum())} of {len(cells)} | {below} | {above} | "
                     f"{flipped} |")
    return "\n".join(lines)


def _directions(cells: pd.DataFrame) -> str:
    """"below / above": how many of ``cells`` lie on each side of the paper's rate."""
    return f"{(cells['direction'] == 'below').sum()} / {(cells['direction'] == 'above').sum()}"


def flips_section(data: SweepData, name: str) -> str:
    """The cells that flip between the params' run and ``name``, as a table."""
    changed = sens.flips(data.cells, name)
    if changed.empty:
        return "No cell changes sides."
    lines = ["| hand | cage | object | scale | params' run | this variant | paper |", "|---|---|---|---|---|---|---|"]
    for r in changed.itertuples(index=False):
        lines.append(f"| {r.hand} | {r.cage} | {r.object} | {r.scale:g} | {r.ours}/{r.n} | {r.ours_variant}/{r.n} | "
                     f"{r.paper}/10 |")
    return "\n".join(lines)


def fit_section(fit: sens.NetFit) -> str:
    """The profile of the fit criterion over the grid and the bootstrap's verdict."""
    lines = [f"| {PARAMETER_TITLES[fit.parameter]} | log-likelihood of the paper's net cells | best in resamples |",
             "|---|---|---|"]
    for value, ll in zip(fit.values, fit.log_likelihood):
        mark = " (params)" if value == fit.base else ""
        best = " **best**" if value == fit.best else ""
        lines.append(f"| {_value(fit.parameter, value)}{mark} | {ll:.2f}{best} | {_percent(fit.best_share[value])} |")
    low, high = fit.interval
    lines.append("")
    lines.append(f"Best: **{_value(fit.parameter, fit.best)}**; 95 % bootstrap interval of the best value "
                 f"{_value(fit.parameter, low)} to {_value(fit.parameter, high)} ({fit.resamples} resamples of "
                 f"{fit.cells} cells). Gain over the params' {_value(fit.parameter, fit.base)}: "
                 f"{fit.gain:.2f} (95 % interval {fit.gain_interval[0]:.2f} to {fit.gain_interval[1]:.2f}; "
                 f"positive in {_percent(fit.gain_positive)} of resamples). "
                 + ("**Clearly better** by the stated test." if fit.clearly_better else
                    "Not clearly better by the stated test: the data do not pin the value down."))
    return "\n".join(lines)


def held_out_section(data: SweepData, name: str) -> str:
    """The articulated hands under the params' run and under ``name``, against the paper."""
    shown = ["base"] if name == "base" else ["base", name]
    table = sens.held_out(data.cells, shown)
    if table.empty:
        return "No articulated hand in this sweep."
    head = "| hand | cage | paper |" + "".join(
        f" {'params' if v == 'base' else 'fitted'}: ours | CMH p | cells ≥ paper |" for v in shown)
    lines = [head, "|" + "---|" * (3 + 3 * len(shown))]
    order = {hc: i for i, hc in enumerate(_hand_cages(data))}
    table = table.assign(_order=[order.get((h, c), 99) for h, c in zip(table["hand"], table["cage"])])
    for (_, hand, cage), group in table.groupby(["_order", "hand", "cage"], sort=True):
        first = group.iloc[0]
        row = f"| {hand} | {cage} | {_percent(first['paper'] / first['paper_n'])} |"
        for v in shown:
            r = group[group["variant"] == v].iloc[0]
            row += f" {_percent(r['ours'] / r['n'])} | {p_text(r['p'])} | {r['at_least_paper']} of {r['cells']} |"
        lines.append(row)
    totals = table.groupby("variant", sort=False)[["ours", "n", "paper", "paper_n", "at_least_paper", "cells"]].sum()
    summary = "; ".join(f"{'params' if v == 'base' else 'fitted'}: "
                        f"{_percent(totals.loc[v, 'ours'] / totals.loc[v, 'n'])}"
                        f" ({totals.loc[v, 'at_least_paper']} of {totals.loc[v, 'cells']} cells ≥ paper)"
                        for v in shown)
    paper_rate = totals.iloc[0]["paper"] / totals.iloc[0]["paper_n"]
    lines.append("")
    lines.append(f"Over the four hands: paper {_percent(paper_rate)}; {summary}.")
    return "\n".join(lines)


def run_section(data: SweepData) -> str:
    info = data.info
    walls = info.get("wall_s") or {}
    total = info.get("total_wall_s")
    grasps = int((data.verdicts["variant"] == "base").sum())
    simulated = [v for v in data.variants if v.derived_from is None and v.name != "base"]
    times = ", ".join(f"{v.name} {walls[v.name] / 60:.1f} min" for v in simulated if v.name in walls)
    total_text = f"**{total / 60:.1f} min** in all (target: 45 min)" if total else "time not recorded"
    machine = info.get("machine", {})
    host = machine.get("cpu", machine) if isinstance(machine, dict) else machine
    return (f"Commit {info.get('commit', '?')[:7]}{' (dirty)' if info.get('dirty') else ''}, params "
            f"`{info.get('params')}`, {grasps} grasps per variant, {len(simulated)} variants simulated "
            f"(verify only, on {info.get('jobs')} workers: {times}), {total_text}; the distance variants derived "
            f"from the params' run. Machine: {host}.")


def render(data: SweepData) -> str:
    """The report's markdown."""
    fitted = fits(data)
    angle = fitted["angle"]
    chosen = angle.names[angle.values.index(angle.best)]  # the best-fitting rotation, adopted or not
    parts = [
        "# What a verdict depends on: the shake test's parameters, varied",
        "",
        "Generated by `python -m geocage.reporting.sensitivity_report` from `shake_sensitivity/verdicts.csv` "
        "(`benchmarks/shake_sensitivity.py`). The paper fixes 10 motions of 100 steps and friction 1; it does not "
        "give the rotation per motion, its speed, or the distance that counts as \"still within a small distance "
        "of the hand\". Each is varied alone here, the others as in the params "
        f"({_value('angle', data.info['base']['angle'])}, "
        f"{_value('angular_speed', data.info['base']['angular_speed'])}, "
        f"{_value('distance_threshold', data.info['base']['distance_threshold'])}), on the same cached grasps. "
        "A turn that does not fit in 100 steps of 1/240 s (90° at π rad/s, 60° at π/2 rad/s) gets the steps it "
        "needs (120, 160), with no hold after it. The success distance needs no simulation: the run records "
        "whether the object touched the floor and its exact final distance "
        "(`geocage.reporting.sensitivity.verdict_at_distance` says why that is exact).",
        "",
        run_section(data),
        "",
        "![shake sensitivity](shake_sensitivity.png)",
        "",
    ]
    for parameter in ("angle", "angular_speed", "distance_threshold"):
        parts += [f"## Mean success against the {PARAMETER_TITLES[parameter]}", "",
                  "Success over the cells of the paper's objects and scales, with its 95 % Wilson interval; "
                  "the paper's mean over the same cells beside it.", "", success_section(data, parameter), ""]
    parts += ["## Cells against the paper's", "",
              "Per variant, the cells whose rate is at least the paper's, and those Fisher's exact test "
              "separates from it (10 grasps a side; Benjamini–Hochberg over the 96 cells). A flip is a cell "
              "that is at or above the paper's rate in one run and below it in the other.", "",
              cells_section(data), ""]
    parts += ["## The fit on the net of points", "",
              "The net is the manipulator whose geometry the paper fixes (a sphere per ball vertex at a small "
              "offset), so it is the instrument for the shake test's unknowns. Criterion: the binomial "
              "log-likelihood of the paper's passes (of 10) in each of its net cells under our rate there, "
              "smoothed as (k + 1/2) / (n + 1); the largest wins. Interval: 2000 bootstrap resamples of our "
              "grasps within each cell (paired across the values) and of the paper's counts as binomial draws, "
              "the best value found anew in each. The stated test for a new default: the best value's 95 % "
              "interval excludes the params' value **and** the 95 % interval of its gain over it lies above 0.",
              "", "### Rotation per motion", "", fit_section(angle), "",
              "### Angular speed (at the params' rotation)", "", fit_section(fitted["angular_speed"]), ""]
    parts += ["## The articulated hands, held out", "",
              "The four hands' columns were not used by the fit: under the fitted rotation they test it. "
              "Per hand and cage, our success over the paper's cells against the paper's, the CMH test "
              "stratified by cell, and the cells at or above the paper's rate."
              + (" The fitted value is the params' own, so only the params' run is shown." if chosen == "base"
                 else ""), "", held_out_section(data, chosen), ""]
    if chosen != "base":
        parts += [f"### Cells that flip under the fitted rotation ({_value('angle', angle.best)})", "",
                  flips_section(data, chosen), ""]
    parts += ["## Every flip, variant by variant", "",
              "Each simulated variant's cells that change sides of the paper's rate against the params' run "
              "(passes of 10 in the params' run, in the variant, and the paper's)."]
    for parameter, axis in data.axes.items():
        for value, name in axis:
            if name == "base" or any(v.name == name and v.derived_from for v in data.variants):
                continue
            count = len(sens.flips(data.cells, name))
            parts += ["", f"<details><summary>{PARAMETER_TITLES[parameter]} {_value(parameter, value)}: "
                      f"{count} cells</summary>", "", flips_section(data, name), "", "</details>"]
    parts += ["", "## Reading", "", reading(data, fitted), ""]
    return "\n".join(parts)


def reading(data: SweepData, fitted: dict[str, sens.NetFit]) -> str:
    """The sentences the numbers support, generated from them."""
    angle, speed = fitted["angle"], fitted["angular_speed"]
    if angle.best == angle.base:
        verdict = (f"The net's cells fit best at the params' own {_value('angle', angle.base)} per motion (95 % "
                   f"interval {_value('angle', angle.interval[0])} to {_value('angle', angle.interval[1])}): the "
                   "default stays.")
    elif angle.clearly_better:
        verdict = (f"The net's cells choose {_value('angle', angle.best)} per motion over the params' "
                   f"{_value('angle', angle.base)} by the stated test; it is the value a default should take.")
    else:
        verdict = (f"The net's cells prefer {_value('angle', angle.best)} per motion, but not clearly over the params' "
                   f"{_value('angle', angle.base)} (interval {_value('angle', angle.interval[0])} to "
                   f"{_value('angle', angle.interval[1])}): the data do not pin the rotation down, and the default "
                   "stays.")
    speed_text = (f"The speed matters to the net's fit (best {_value('angular_speed', speed.best)}, clearly better)."
                  if speed.clearly_better else
                  f"The speed does not clearly change the net's fit (best {_value('angular_speed', speed.best)}).")
    return " ".join([verdict, speed_text, _groups_reading(data), _distance_reading(data)])


def _group_rate(data: SweepData, name: str, net: bool) -> float:
    rows = data.verdicts[(data.verdicts["variant"] == name) & ((data.verdicts["hand"] == "net") == net)]
    return float(rows["passed"].mean()) if len(rows) else float("nan")


def _groups_reading(data: SweepData) -> str:
    """How the net and the articulated hands each move between the smallest and largest rotation."""
    axis = data.axes["angle"]
    (low, low_name), (high, high_name) = axis[0], axis[-1]
    texts, spans = [], []
    for net, title in ((False, "the articulated hands' success"), (True, "the net's")):
        first, last = _group_rate(data, low_name, net), _group_rate(data, high_name, net)
        spans.append(last - first)
        texts.append(f"{title} {'falls' if last < first else 'rises'} from {share(first)} at {_value('angle', low)} "
                     f"to {share(last)} at {_value('angle', high)} "
                     f"({share(_group_rate(data, 'base', net))} at the params' "
                     f"{_value('angle', data.info['base']['angle'])})")
    hands, net = abs(spans[0]), abs(spans[1])
    tail = (" The net, the one instrument the fit may use, barely sees the rotation, which is why it cannot pin it "
            "down; the hands depend on it." if net < hands / 2 else "")
    return f"Over all cells, {texts[0]}; {texts[1]}.{tail}"


def _distance_reading(data: SweepData) -> str:
    """How many verdicts the success distance changes."""
    base = data.verdicts[data.verdicts["variant"] == "base"].set_index(sens.LABELS)["passed"]
    texts = []
    for value, name in data.axes["distance_threshold"]:
        if name == "base":
            continue
        other = data.verdicts[data.verdicts["variant"] == name].set_index(sens.LABELS)["passed"]
        changed = int((other.reindex(base.index) != base).sum())
        texts.append(f"{changed} of {len(base)} at {_value('distance_threshold', value)}")
    return ("The success distance changes almost nothing (verdicts that differ from the params' run: "
            + ", ".join(texts) + "): an object still in the hand rests against it, and one that left it is far "
            "away by the end.")


def fits(data: SweepData) -> dict[str, sens.NetFit]:
    """The net fit of the rotation and of the speed."""
    return {parameter: sens.net_fit(data.verdicts, data.paper, data.axes[parameter], data.info["base"][parameter],
                                    parameter) for parameter in ("angle", "angular_speed")}


def choice(data: SweepData, verify: dict, link: str = "shake_sensitivity.md") -> str:
    """One sentence for the Table I report: what the sweep says of the run's rotation per motion
    (``verify``: the run's verify params), with a link to the sweep's report (``link``: its path
    from where the sentence is read)."""
    angle = fits(data)["angle"]
    run_angle = math.degrees(verify["angle"])
    interval = f"{_value('angle', angle.interval[0])} to {_value('angle', angle.interval[1])}"
    fitted = (f"fitted on the net's {angle.cells} cells, the paper's rates are likeliest at "
              f"{_value('angle', angle.best)} of the simulated {', '.join(_value('angle', v) for v in angle.values)} "
              f"(95 % bootstrap interval {interval})")
    if math.isclose(run_angle, angle.best, abs_tol=1e-6) and angle.best == angle.base:
        why = "the run's value is the sweep's own and fits best"
    elif math.isclose(run_angle, angle.best, abs_tol=1e-6) and angle.clearly_better:
        why = (f"clearly better than the sweep's base {_value('angle', angle.base)} by the stated test, so it is "
               "the default")
    elif math.isclose(run_angle, angle.base, abs_tol=1e-6):
        best, run = _value("angle", angle.best), _value("angle", run_angle)
        why = (f"the run keeps {run} although {best} fits clearly better" if angle.clearly_better else
               f"{best} is not clearly better than {run} by the stated test: the data do not pin the rotation "
               "down, and the default stays")
    else:
        why = "this run's value is a setting, not the fit"
    return f"{fitted}; {why} ([{link}]({link}))"


def plot(data: SweepData, path: Path) -> None:
    """Rows: S², S¹; columns: the three parameters; per hand the mean success with its Wilson band
    and the paper's mean as a dashed line."""
    plt = _pyplot()
    parameters = ["angle", "angular_speed", "distance_threshold"]
    fig, axes = plt.subplots(2, 3, figsize=(13.0, 6.4), sharey=True, squeeze=False)
    table = data.success.set_index(["variant", "hand", "cage"])
    for row, cage in enumerate(("S2", "S1")):
        for col, parameter in enumerate(parameters):
            ax = axes[row][col]
            axis = data.axes[parameter]
            x = np.array([v / math.pi if parameter == "angular_speed" else v for v, _ in axis])
            for hand, hand_cage in _hand_cages(data):
                if hand_cage != cage:
                    continue
                rows = [table.loc[(name, hand, cage)] for _, name in axis]
                rate = np.array([100 * r["rate"] for r in rows])
                colour = HAND_COLOURS.get(hand)
                ax.fill_between(x, [100 * r["low"] for r in rows], [100 * r["high"] for r in rows], color=colour,
                                alpha=0.12, lw=0)
                ax.plot(x, rate, marker=HAND_MARKERS.get(hand, "o"), ms=4, color=colour, lw=1.2, label=hand)
                ax.axhline(100 * _paper_mean(data, hand, cage), color=colour, ls="--", lw=0.8)
            base = data.info["base"][parameter]
            ax.axvline(base / math.pi if parameter == "angular_speed" else base, color="0.6", lw=0.8, ls=":")
            ax.set_xticks(x, [_value(parameter, v) for v, _ in axis], fontsize=8)
            ax.set_ylim(-3, 103)
            ax.grid(axis="y", color="0.9", lw=0.6)
            ax.set_title(f"{'sphere ($S^2$)' if cage == 'S2' else 'circle ($S^1$)'}: {PARAMETER_TITLES[parameter]}",
                         fontsize=9)
            if col == 0:
                ax.set_ylabel("success, %")
            if col == 2:
                ax.legend(fontsize=7.5, loc="center left", bbox_to_anchor=(1.02, 0.5), frameon=False)
    fig.suptitle("Mean success against each shake parameter (95 % Wilson bands; dashed: the paper's mean; "
                 "dotted: the params' value)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def write_report(folder: Path) -> Path:
    """Write ``shake_sensitivity.md`` and ``.png`` beside the sweep's folder; returns the markdown's path."""
    data = load(folder)
    markdown = Path(folder).parent / "shake_sensitivity.md"
    plot(data, Path(folder).parent / "shake_sensitivity.png")
    markdown.write_text(render(data))
    return markdown


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    folder = Path(argv[0]) if argv else Path(__file__).resolve().parents[2] / "reports" / "shake_sensitivity"
    print(f"wrote {write_report(folder)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
