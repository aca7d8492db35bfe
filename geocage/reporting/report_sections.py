"""The sections and figures of a generated report (geocage.reporting.report): each a
function of the folder's data, returning Markdown or a dict of named figures."""

from __future__ import annotations

import json
from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd

from geocage.reporting.replicates import _percent, disagreement, grasp_fractions, variance_split
from geocage.reporting.stats import (ALPHA, against_paper, expected_false_positives, mcnemar_test, p_text, paired_tests,
                                     pooled_tests, verdict_counts)
from geocage.reporting.tables import HAND_TITLES

LABELS = ["object", "scale", "sample", "hand", "cage"]
CAGE = {"S2": "S²", "S1": "S¹"}


def percent(k: int, n: int) -> str:
    return f"{100 * k / n:.1f} %" if n else "–"


def p_is(p: float, name: str = "p") -> str:
    """``p = 0.033``, ``p < 0.001``, or ``p undefined`` (no stratum or pair varies)."""
    text = p_text(p)
    if text == "–":
        return f"{name} undefined"
    return f"{name} {text}" if text.startswith("<") else f"{name} = {text}"


def odds_text(odds: float) -> str:
    return f"{odds:.2f}" if np.isfinite(odds) else "–"


def hand_name(hand: str) -> str:
    return HAND_TITLES.get(hand, hand)


def _duration(start: str, end: str) -> str:
    seconds = int((datetime.fromisoformat(end) - datetime.fromisoformat(start)).total_seconds())
    hours, rest = divmod(seconds, 3600)
    return (f"{hours} h " if hours else "") + f"{rest // 60} min {rest % 60} s"


def _command(run: dict) -> str:
    """The run's pipeline.py command with what does not change its results left out."""
    words, skip = ["python", "pipeline.py"], {"--store", "--reports", "--jobs", "-j", "--scheduler"}
    command, i = run["command"][1:], 0
    while i < len(command):
        word = command[i]
        if word in skip:
            i += 2
            continue
        if word == "--params":  # as given from the project's root: params.yaml, params/extra.yaml
            path = Path(command[i + 1])
            words += [word, "/".join(path.parts[-2:]) if path.parent.name == "params" else path.name]
            i += 2
            continue
        if word != "--no-progress":
            words.append(word)
        i += 1
    return " ".join(words)


def provenance(data) -> dict[str, str]:
    run = data.run
    git = run.get("git", {})
    commit = git.get("commit") or "unknown"
    return {"commit": commit[:7], "commit_full": commit,
            "dirty": " (the checkout had uncommitted changes; the artefacts' keys name the code they ran)"
            if git.get("dirty") else "",
            "finished": run["finished"][:16].replace("T", " ") + " UTC",
            "wall_time": _duration(run["started"], run["finished"]),
            "params_sha256": run["params_sha256"][:12], "command": _command(run),
            "cpu": f"{run['environment'].get('cpu', '?')}, {run['environment'].get('cores', '?')} cores",
            "grasps": str(len(data.grasps)), "rows": str(len(data.results))}


def _hand_keys(cells: pd.DataFrame) -> list[tuple[str, str]]:
    return list(dict.fromkeys(zip(cells["hand"], cells["cage"])))


def summary_figures(data) -> dict[str, str]:
    """Named figures for the templates' prose: per hand and cage (``<hand>_<cage>``) our mean
    success, the paper's, CMH p and odds ratio; and how many cells differ."""
    out = {}
    cells, pooled = data.cells, data.pooled
    for row in pooled.itertuples(index=False):
        key = f"{row.hand}_{row.cage}"
        out[f"ours_{key}"], out[f"paper_{key}"] = percent(row.ours, row.n), percent(row.paper, row.paper_n)
        out[f"counts_{key}"] = f"{row.ours} of {row.n} against {row.paper} of {row.paper_n}"
        out[f"cmh_p_{key}"], out[f"odds_{key}"] = p_text(row.p), odds_text(row.odds_ratio)
    significant, corrected = cells["p"] < ALPHA, cells["q"] < ALPHA
    out.update({"cells": str(len(cells)), "cells_p": str(int(significant.sum())),
                "cells_q": str(int(corrected.sum())),
                "cells_p_below": str(int((significant & (cells["direction"] == "below")).sum())),
                "cells_p_above": str(int((significant & (cells["direction"] == "above")).sum())),
                "cells_q_below": str(int((corrected & (cells["direction"] == "below")).sum())),
                "cells_q_above": str(int((corrected & (cells["direction"] == "above")).sum())),
                "paper_k": str(int(cells["paper_n"].iloc[0])) if len(cells) else "10",
                "our_k": str(int(cells["n"].max())) if len(cells) else "–"})
    out["chance_cells"] = f"{ALPHA * len(cells):.1f}"
    out["chance_expected"] = f"{expected_false_positives(cells):.1f}" if len(cells) else "0"
    for obj, part in data.results.groupby("object", sort=False):  # genus of the noisy remeshes
        low, high = int(part["genus"].min()), int(part["genus"].max())
        out[f"genus_{obj}"] = f"{low}" if low == high else f"{low}–{high}"
    k = int(cells["paper_n"].iloc[0]) if len(cells) else 10
    ours_n = int(cells["n"].max()) if len(cells) else k
    out["min_detectable"] = f"{min_detectable(ours_n, k)} points"
    params = data.run["params"]
    out.update({"ranking": params["scores"]["ranking"], "hop_distance": params["scores"]["hop_distance"],
                "finger_motors": params["verify"]["finger_motors"]})
    out.update(shake_figures(data.folder, params["verify"]))
    out["pooled_reading"] = pooled_reading(pooled)
    for name, (verdicts, _) in data.ablations.items():
        out.update(ablation_figures(name, verdicts, data.paper))
    if data.shakes is not None:
        out.update(replicate_figures(data.shakes))
    return out


def shake_figures(folder: Path, verify: dict, link: str = "shake_sensitivity.md") -> dict[str, str]:
    """The run's shake parameters (``shake_setting``) and why they are what they are
    (``shake_choice``): the fit of ``folder/shake_sensitivity`` when the folder has the sweep
    (``link``: the path of its report from where the sentence is read)."""
    from geocage.reporting import sensitivity_report

    speed = verify["angular_speed"] / np.pi
    speed_text = {0.5: "π/2", 1.0: "π"}.get(round(speed, 9), f"{speed:g}π")
    setting = (f"`verify.angle` {np.degrees(verify['angle']):g}° per motion at {speed_text} rad/s, a pass "
               f"within {verify['distance_threshold'] * 1000:g} mm")
    sweep = folder / "shake_sensitivity"
    if not (sweep / "verdicts.csv").is_file():
        return {"shake_setting": setting, "shake_choice": "the paper gives none of the three; no sweep in this folder"}
    return {"shake_setting": setting, "shake_choice": sensitivity_report.choice(sensitivity_report.load(sweep), verify,
                                                                                     link)}


def replicate_figures(shakes: pd.DataFrame) -> dict[str, str]:
    """Over all grasps: R, grasps with mixed verdicts, and how often replicate 1 (Table I's
    verdict) and any single shake disagree with the grasp's majority."""
    fractions = grasp_fractions(shakes)
    decided = fractions[fractions["majority"].notna()]
    first = int((decided["first"].astype(bool) != decided["majority"].astype(bool)).sum())
    merged = shakes.merge(decided[LABELS + ["majority"]], on=LABELS)
    single = int((merged["passed"] != merged["majority"].astype(bool)).sum())
    mixed = int(((fractions["shake_passes"] > 0) & (fractions["shake_passes"] < fractions["shakes"])).sum())
    majority_passes = int(decided["majority"].astype(bool).sum())
    return {"replicates_r": str(int(fractions["shakes"].max())), "replicate_grasps": str(len(fractions)),
            "replicate_mixed": f"{mixed} ({percent(mixed, len(fractions))})",
            "replicate_first": f"{first} of {len(decided)} ({percent(first, len(decided))})",
            "replicate_single": f"{single} of {len(merged)} ({percent(single, len(merged))})",
            "replicate_majority_passes": f"{majority_passes} of {len(decided)}",
            "replicate_first_passes": f"{int(decided['first'].astype(bool).sum())} of {len(decided)}"}


def ablation_figures(name: str, verdicts: pd.DataFrame, paper: pd.DataFrame) -> dict[str, str]:
    """An ablation's figures: per hand and cage the variant's success (``NAME_<hand>_<cage>``)
    and its CMH p against the paper (``NAME_cmh_p_<hand>_<cage>``); over the hands other than
    the net, both sides against the paper (``NAME_hands_baseline``, ``NAME_hands_variant``);
    and McNemar over all its grasps (``NAME_mcnemar``)."""
    out = {}
    for side in ("baseline", "variant"):
        cells = against_paper(verdict_counts(verdicts, side), paper)
        for row in pooled_tests(cells).itertuples(index=False):
            prefix = name if side == "variant" else f"{name}_baseline"
            out[f"{prefix}_{row.hand}_{row.cage}"] = percent(row.ours, row.n)
            out[f"{prefix}_cmh_p_{row.hand}_{row.cage}"] = p_is(row.p)
        hands = cells[cells["hand"] != "net"].assign(hand="hands", cage="all")
        if len(hands):
            r = next(pooled_tests(hands).itertuples(index=False))
            out[f"{name}_hands_{side}"] = (f"{r.ours} of {r.n} ({percent(r.ours, r.n)}) against the paper's {r.paper} "
                                           f"of {r.paper_n} ({percent(r.paper, r.paper_n)}; CMH {p_is(r.p)})")
            out[f"{name}_hands_{side}_reading"] = _direction(r)
    test = mcnemar_test(verdicts["baseline"], verdicts["variant"])
    out[f"{name}_mcnemar"] = (f"of {test['grasps']} grasps {test['b_only']} pass only with the variant and "
                              f"{test['a_only']} only without it (McNemar {p_is(test['p'])})")
    return out


def min_detectable(n_a: int, n_b: int) -> int:
    """The smallest difference of rates, in percentage points, that Fisher's exact test finds at
    p < 0.05 between passes / n_a and passes / n_b (the best case: one side at 0 or 100 %)."""
    from geocage.reporting.stats import fisher_p

    best = 100
    for a in range(n_a + 1):
        for b in range(n_b + 1):
            if fisher_p(a, n_a, b, n_b) < ALPHA:
                best = min(best, round(abs(100 * a / n_a - 100 * b / n_b)))
    return best


def pooled_reading(pooled: pd.DataFrame) -> str:
    """Sentences on the pooled tests: the hands whose CMH test is significant, in the
    direction of the Mantel–Haenszel odds ratio; those where it is not; and those whose
    cells do not share one odds ratio (Breslow–Day p < 0.05)."""
    if pooled.empty:
        return ""

    def name(r):
        return (f"{hand_name(r.hand)} {CAGE[r.cage]} ({percent(r.ours, r.n)} against {percent(r.paper, r.paper_n)}, "
                f"{p_is(r.p)})")
    rows = list(pooled.itertuples())
    below = [name(r) for r in rows if r.p < ALPHA and r.odds_ratio < 1]
    above = [name(r) for r in rows if r.p < ALPHA and r.odds_ratio > 1]
    rest = [name(r) for r in rows if not (r.p < ALPHA and r.odds_ratio != 1)]
    mixed = [f"{hand_name(r.hand)} {CAGE[r.cage]} ({r.above} {'cell' if r.above == 1 else 'cells'} above, "
             f"{r.below} below)"
             for r in rows if r.equal_odds_p < ALPHA]
    parts = []
    if below:
        parts.append("Below the paper's, pooled over the cells (CMH p < 0.05, odds ratio below 1): "
                     + "; ".join(below) + ".")
    if above:
        parts.append("Above it: " + "; ".join(above) + ".")
    if rest:
        parts.append("Not significant (CMH p ≥ 0.05; not detectable at these sample sizes, which is not the same "
                     "as equal): " + "; ".join(rest) + ".")
    if mixed:
        parts.append("The cells' odds ratios differ more than chance allows (Breslow–Day p < 0.05, an asymptotic "
                     "test and rough at counts this small) for " + "; ".join(mixed) + ": the pooled figures "
                     "average over cells that differ from the paper's by different amounts or in opposite "
                     "directions; the cell table shows which.")
    return " ".join(parts)


def _direction(r) -> str:
    """A pooled test's reading: below / above the paper's (by the odds ratio) or not significant."""
    if r.p < ALPHA and r.odds_ratio < 1:
        return "below the paper's"
    if r.p < ALPHA and r.odds_ratio > 1:
        return "above the paper's"
    return "not significantly different from the paper's"


def compact_reading(pooled: pd.DataFrame) -> str:
    """The pooled tests in one sentence: which hands are below or above the paper's (CMH
    p < 0.05, by the odds ratio) and which are not significantly different."""
    groups = {"below": [], "above": [], "not significantly different": []}
    for r in pooled.itertuples():
        side = ("below" if r.odds_ratio < 1 else "above") if r.p < ALPHA and r.odds_ratio != 1 else \
            "not significantly different"
        groups[side].append(f"{hand_name(r.hand)} {CAGE[r.cage]} ({p_is(r.p)})")
    parts = [f"{side} the paper's: {', '.join(names)}" if side != "not significantly different"
             else f"not significantly different: {', '.join(names)}" for side, names in groups.items() if names]
    return "Pooled over each hand's cells (Cochran–Mantel–Haenszel), " + "; ".join(parts) + "."


def _mark(row) -> str:
    """``**`` round a cell different from the paper's after Benjamini–Hochberg, † at p < 0.05 only."""
    text = f"{100 * row.ours / row.n:.0f} / {100 * row.paper / row.paper_n:.0f}"
    if row.q < ALPHA:
        return f"**{text}**"
    return text + " †" if row.p < ALPHA else text


def cell_table(data) -> str:
    """Every cell: ours / paper in percent, marked where the tests say they differ."""
    cells = data.cells
    if cells.empty:
        return "(no cell of this run is in the paper's Table I)"
    keys = _hand_keys(cells)
    header = ["object", "scale"] + [f"{hand_name(h)} {CAGE[c]}" for h, c in keys]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    indexed = cells.set_index(["object", "scale", "hand", "cage"])
    for obj, scale in dict.fromkeys(zip(cells["object"], cells["scale"])):
        entries = []
        for hand, cage in keys:
            entries.append(_mark(indexed.loc[(obj, scale, hand, cage)]) if (obj, scale, hand, cage) in indexed.index
                           else "–")
        lines.append(f"| {obj} | {scale:g} | " + " | ".join(entries) + " |")
    return "\n".join(lines)


def score_table(data) -> str:
    """Curvature and winding columns, ours against the paper's (mean ± std over the samples)."""
    merged = data.table.merge(data.paper, on=["object", "scale"], how="left", suffixes=("", "_paper"))
    lines = ["| object | scale | S/π ours | S/π paper | W/π ours | W/π ours, paper-literal | W/π paper |",
             "|---|---|---|---|---|---|---|"]

    def paper_value(row, name):
        mean = row.get(f"{name}_mean_paper")
        return "–" if pd.isna(mean) else f"{mean:.2f} ± {row[f'{name}_std_paper']:.2f}"

    for _, r in merged.iterrows():
        lines.append(f"| {r['object']} | {r['scale']:g} | {r['sphere_score_pi_mean']:.2f} ± "
                     f"{r['sphere_score_pi_std']:.2f} | {paper_value(r, 'sphere_score_pi')} | "
                     f"{r['winding_pi_mean']:.2f} ± {r['winding_pi_std']:.2f} | {r['winding_paper_pi_mean']:.2f} ± "
                     f"{r['winding_paper_pi_std']:.2f} | {paper_value(r, 'winding_pi')} |")
    return "\n".join(lines)


def pooled_table(data) -> str:
    if data.pooled.empty:
        return "(no cell of this run is in the paper's Table I)"
    lines = ["| cage | hand | cells | ours | paper | CMH p | MH odds ratio | Breslow–Day p |",
             "|---|---|---|---|---|---|---|---|"]
    for r in data.pooled.itertuples(index=False):
        lines.append(f"| {CAGE[r.cage]} | {hand_name(r.hand)} | {r.cells} | {percent(r.ours, r.n)} ({r.ours}/{r.n}) | "
                     f"{percent(r.paper, r.paper_n)} ({r.paper}/{r.paper_n}) | {p_text(r.p)} | "
                     f"{odds_text(r.odds_ratio)} | {p_text(r.equal_odds_p)} |")
    return "\n".join(lines)


def _cell_line(r) -> str:
    return (f"- {hand_name(r.hand)}, {CAGE[r.cage]}, {r.object} at scale {r.scale:g}: {r.ours}/{r.n} against "
            f"{r.paper}/{r.paper_n} ({p_is(r.p)}, {p_is(r.q, 'q')})")


def differences(data) -> str:
    """The cells different after Benjamini–Hochberg, both directions; then those at p < 0.05 only."""
    cells = data.cells
    if cells.empty:
        return "(no cell of this run is in the paper's Table I)"
    lines = []
    for direction, words in (("below", "below the paper"), ("above", "above the paper")):
        chosen = cells[(cells["q"] < ALPHA) & (cells["direction"] == direction)]
        lines += [f"**{words.capitalize()} after Benjamini–Hochberg** ({len(chosen)}):", ""]
        lines += [_cell_line(r) for r in chosen.itertuples(index=False)] or ["- none"]
        lines.append("")
    loose = cells[(cells["p"] < ALPHA) & ~(cells["q"] < ALPHA)]
    lines += [f"**At p < 0.05 before correction only** ({len(loose)}):", ""]
    lines += [_cell_line(r) for r in loose.itertuples(index=False)] or ["- none"]
    return "\n".join(lines)


def in_hand_order(frame: pd.DataFrame, run: dict) -> pd.DataFrame:
    """Rows with ``hand`` and ``cage`` in the reports' order: S² first, hands as the run's
    params list them (others by name after them, ``all`` last)."""
    hands = run["params"].get("hands", {})

    def key(row):
        named = hands.get(row["cage"], [])
        return ({"S2": 0, "S1": 1}.get(row["cage"], 2),
                named.index(row["hand"]) if row["hand"] in named else len(named), str(row["hand"]))

    order = sorted(range(len(frame)), key=lambda i: key(frame.iloc[i]))
    return frame.iloc[order].reset_index(drop=True)


def _paired_rows(table: pd.DataFrame, a: str, b: str, a_name: str, b_name: str, run: dict) -> list[str]:
    tests = in_hand_order(paired_tests(table, a, b), run)
    lines = [f"| cage | hand | grasps | {a_name} | {b_name} | {a_name} only | {b_name} only | McNemar p |",
             "|---|---|---|---|---|---|---|---|"]
    for r in tests.itertuples(index=False):
        cage, hand = ("all", "all") if r.hand == "all" else (CAGE[r.cage], hand_name(r.hand))
        lines.append(f"| {cage} | {hand} | {r.grasps} | {r.a} | {r.b} | {r.a_only} | {r.b_only} | {p_text(r.p)} |")
    return lines


def ablations(data) -> str:
    """Each paired ablation: what changed, and McNemar's test per hand and cage."""
    if not data.ablations:
        return "(no paired ablation in this folder's ablations/)"
    lines = []
    for name, (verdicts, info) in data.ablations.items():
        where = f", only `--where {info['where']}`" if info.get("where") else ""
        walls = info.get("wall_s", {})
        lines += [f"### {name}", "",
                  f"`{' '.join('-P ' + o for o in info['overrides'])}` against the params as they are "
                  f"({info['params']}{where}): {info['grasps']} grasps, commit {info['commit'][:7]}"
                  f"{' (uncommitted changes)' if info.get('dirty') else ''}; wall time "
                  f"{walls.get('variant', '?')} s for the variant's tasks.", ""]
        lines += _paired_rows(verdicts, "baseline", "variant", "params", "variant", data.run)
        lines.append("")
    return "\n".join(lines).rstrip()


def replicates(data) -> str:
    """The replicate shakes' agreement (if the folder has a replicates/ run)."""
    if data.shakes is None:
        return "(no replicate run in replicates/)"
    fractions = grasp_fractions(data.shakes)
    r_max = int(fractions["shakes"].max())
    split = variance_split(fractions, ["hand", "cage"]).merge(disagreement(data.shakes), on=["hand", "cage", "grasps"])
    split = in_hand_order(split, data.run)
    run = data.shakes_run or {}
    commit = (run.get("git") or {}).get("commit") or "unknown"
    wall = f", {_duration(run['started'], run['finished'])} wall" if run.get("started") and run.get("finished") else ""
    lines = [f"Every grasp of this run shaken {r_max} times with independent rotation seeds "
             f"(`-P verify.replicates={r_max}`; replicate 1 is the verdict above), commit {commit[:7]}{wall}.", "",
             "| cage | hand | grasps | mean pass fraction | grasps with mixed verdicts | one shake against the "
             "majority | replicate 1 against the majority | variance within grasps |",
             "|---|---|---|---|---|---|---|---|"]
    for r in split.itertuples(index=False):
        lines.append(f"| {CAGE[r.cage]} | {hand_name(r.hand)} | {r.grasps} | {100 * r.mean:.1f} % | {r.mixed} | "
                     f"{_share(r.any_shake)} | {_share(r.first_shake)} | {_share(r.within_share)} |")
    return "\n".join(lines)


def replicate_cells(data) -> str:
    """Per cell: the mean pass fraction of its grasps over the R shakes, and the share of the
    single shake's variance that lies within grasps (between their shakes)."""
    if data.shakes is None:
        return ""
    fractions = grasp_fractions(data.shakes)
    cells = variance_split(fractions, ["hand", "cage", "object", "scale"])
    keys = [(r["hand"], r["cage"]) for _, r in in_hand_order(cells[["hand", "cage"]].drop_duplicates(),
                                                              data.run).iterrows()]
    indexed = cells.set_index(["object", "scale", "hand", "cage"])
    header = ["object", "scale"] + [f"{hand_name(h)} {CAGE[c]}" for h, c in keys]
    lines = ["Per cell: mean pass fraction over the shakes, and (after the slash) the share of the variance "
             "within grasps; – where every shake of every grasp agrees.", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    order = object_order(data.run)
    for obj, scale in sorted(dict.fromkeys(zip(cells["object"], cells["scale"])),
                             key=lambda cell: (order(cell[0]), cell[0], cell[1])):
        entries = []
        for hand, cage in keys:
            if (obj, scale, hand, cage) not in indexed.index:
                entries.append("–")
                continue
            r = indexed.loc[(obj, scale, hand, cage)]
            entries.append(f"{100 * r['mean']:.0f} / {_share(r['within_share'])}")
        lines.append(f"| {obj} | {scale:g} | " + " | ".join(entries) + " |")
    return "\n".join(lines)


def object_order(run: dict):
    """A sort key: an object's place in the run's ``experiment.objects`` (others after them)."""
    place = {name: i for i, name in enumerate(run["params"]["experiment"].get("objects", []))}
    return lambda name: place.get(name, len(place))


def _share(value) -> str:
    return _percent(value)


def hosts(data) -> str:
    """This run's verdicts against another machine's of the same tasks: McNemar, and the flips."""
    if not data.hosts:
        return "(no other host's verdicts in hosts/)"
    lines = []
    mine = data.grasps[LABELS + ["passed"]]
    for name, (theirs, info) in data.hosts.items():
        paired = mine.merge(theirs[LABELS + ["passed"]], on=LABELS, suffixes=("_here", "_there"),
                            validate="one_to_one")
        flips = paired[paired["passed_here"] != paired["passed_there"]]
        counts = verdict_counts(paired, "passed_here").merge(verdict_counts(paired, "passed_there"),
                                                              on=["hand", "cage", "object", "scale"])
        moved = counts[counts["ours_x"] != counts["ours_y"]]
        test = mcnemar_test(paired["passed_here"], paired["passed_there"])
        lines += [f"### {name}", "", f"{info.get('description', '')} ({len(paired)} grasps paired). "
                  f"{len(flips)} verdicts differ: {test['a_only']} pass here only, {test['b_only']} there only "
                  f"(McNemar {p_is(test['p'])}); {len(moved)} cells move:", ""]
        lines += [f"- {hand_name(r.hand)}, {CAGE[r.cage]}, {r.object} at scale {r.scale:g}: {r.ours_y}/{r.n_y} there, "
                  f"{r.ours_x}/{r.n_x} here" for r in moved.itertuples(index=False)] or ["- none"]
        lines.append("")
    return "\n".join(lines).rstrip()


def gallery(data, captions_file: Path) -> str:
    """A picture for each cell below the paper at p < 0.05 that has one in figures/failures/."""
    captions = json.loads(captions_file.read_text()) if captions_file.is_file() else {}
    below = data.cells[(data.cells["p"] < ALPHA) & (data.cells["direction"] == "below")]
    rows, missing = [], []
    for r in below.itertuples(index=False):
        picture = f"figures/failures/{r.hand}_{r.cage}_{r.object}_s{r.scale:g}.png"
        if (data.folder / picture).is_file():
            rows.append(f"| [{hand_name(r.hand)}, {CAGE[r.cage]}, {r.object}, scale {r.scale:g}]({picture}) | "
                        f"{r.ours}/{r.n} against {r.paper}/{r.paper_n} ({p_is(r.p)}) | "
                        f"{captions.get(Path(picture).name, '')} |")
        elif (data.folder / f"figures/failure_{r.hand}_{r.cage}_{r.object}_s{r.scale:g}.png").is_file():
            shown = f"figures/failure_{r.hand}_{r.cage}_{r.object}_s{r.scale:g}.png"
            rows.append(f"| [{hand_name(r.hand)}, {CAGE[r.cage]}, {r.object}, scale {r.scale:g}]({shown}) | "
                        f"{r.ours}/{r.n} against {r.paper}/{r.paper_n} ({p_is(r.p)}) | pictured and explained above |")
        else:
            missing.append(f"{hand_name(r.hand)} {CAGE[r.cage]} {r.object} {r.scale:g}")
    if not rows and not missing:
        return "(no cell below the paper at p < 0.05)"
    lines = ["| cell | ours / paper | what the picture shows |", "|---|---|---|"] + rows if rows else []
    if missing:
        lines += ["", "No picture yet: " + "; ".join(missing) + "."]
    return "\n".join(lines)


def objects_table(data) -> str:
    """Per cage, passes / grasps per object (scales and samples pooled) and hand."""
    grasps = data.grasps
    lines = []
    for cage in ("S2", "S1"):
        rows = grasps[grasps["cage"] == cage]
        if rows.empty:
            continue
        named = data.run["params"].get("hands", {}).get(cage, [])  # the params' order, then any other
        hands = [h for h in named if (rows["hand"] == h).any()] + sorted(set(rows["hand"]) - set(named))
        lines += [f"**{CAGE[cage]}**, passes / grasps", "", "| object | " + " | ".join(hand_name(h) for h in hands)
                  + " |", "|---|" + "---|" * len(hands)]
        order = object_order(data.run)
        for obj, part in sorted(rows.groupby("object", sort=False), key=lambda item: order(item[0])):
            entries = [f"{int(part[part.hand == h].passed.sum())}/{int((part.hand == h).sum())}" for h in hands]
            lines.append(f"| {obj} | " + " | ".join(entries) + " |")
        lines.append("")
    return "\n".join(lines).rstrip()


def heldout_table(data) -> str:
    """Per hand and cage: success on the paper's objects (those its choices were tuned on)
    against the other objects of this experiment, with Fisher's exact test on the pooled counts."""
    from geocage.reporting.stats import fisher_p

    grasps = data.grasps
    tuned = grasps["object"].isin(set(data.paper["object"]))
    if tuned.all() or not tuned.any():
        return "(this experiment has no objects beside the paper's, or none of them)"
    lines = ["| cage | hand | the paper's objects | the other objects | Fisher p |", "|---|---|---|---|---|"]
    for cage in ("S2", "S1"):
        named = data.run["params"].get("hands", {}).get(cage, [])
        for hand in named:
            rows = grasps[(grasps["cage"] == cage) & (grasps["hand"] == hand)]
            if rows.empty:
                continue
            a, b = rows[tuned.loc[rows.index]], rows[~tuned.loc[rows.index]]
            ka, kb = int(a["passed"].sum()), int(b["passed"].sum())
            lines.append(f"| {CAGE[cage]} | {hand_name(hand)} | {percent(ka, len(a))} ({ka}/{len(a)}) | "
                         f"{percent(kb, len(b))} ({kb}/{len(b)}) | {p_text(fisher_p(ka, len(a), kb, len(b)))} |")
    return "\n".join(lines)


def certificate_summary(data) -> str:
    """The caging certificate against the shake test, over all grasps, from results.csv's
    ``certificate`` and ``escape_lift`` columns and timings.csv."""
    grasps = data.grasps
    if "certificate" not in grasps.columns or not grasps["certificate"].astype(str).isin(
            ("escaped", "no_escape_found")).any():
        return "(no certificate in this run)"
    held, escaped = grasps["passed"].astype(bool), grasps["certificate"] == "escaped"
    dropped = ~held
    not_cages = held & escaped
    no_lift = not_cages & (grasps["escape_lift"] <= 0)
    by_hand = (grasps[not_cages].groupby(["hand", "cage"]).size()
               .reindex(pd.MultiIndex.from_frame(grasps[["hand", "cage"]].drop_duplicates())).fillna(0).astype(int))
    held_by = grasps[held].groupby(["hand", "cage"]).size()
    worst = sorted(by_hand.items(), key=lambda item: -item[1])[:3]
    worst_text = "; ".join(f"{hand_name(h)} {CAGE[c]} {k} of its {int(held_by.get((h, c), 0))} passes"
                           for (h, c), k in worst)
    fell = dropped & (grasps["fell"].astype(bool) | grasps["decided_by"].isin(("floor", "reach")))
    found = int((fell & escaped).sum())  # as certificate.md's "dropped, escape found"
    lines = [f"- Of the {int(fell.sum())} grasps whose object the shake test dropped (on the floor, or below the "
             f"hand's reach for good), the certificate found a way out for {found} ({percent(found, int(fell.sum()))}); "
             f"{int(fell.sum()) - found} were dropped although none was found within the budget. "
             f"{int((dropped & ~fell).sum())} other failures ended with the object near the hand but farther than "
             "the success distance.",
             f"- Of the {int(held.sum())} grasps the shake test held, {int(not_cages.sum())} "
             f"({percent(int(not_cages.sum()), int(held.sum()))}) are not cages: a way out exists, and for "
             f"{int(no_lift.sum())} of them it needs no lift at all (escape lift 0). Most: {worst_text}."]
    timings = data.folder / "timings.csv"
    if timings.is_file():
        t = pd.read_csv(timings)
        certify, verify = t[t["stage"] == "certify"]["wall_time_s"], t[t["stage"] == "verify"]["wall_time_s"]
        if len(certify):
            lines.append(f"- Cost: {certify.sum():,.0f} s of certify task time over {len(certify)} grasps (median "
                         f"{certify.median():.2f} s, at most {certify.max():.2f} s), against verify's "
                         f"{verify.sum():,.0f} s (`timings.csv`, this run's machine).")
    return "\n".join(lines)


def headline(data, begin: str, end: str) -> str:
    """The README's generated block: per hand and cage, ours against the paper's, and the tests."""
    lines = [begin, "", "| cage | hand | ours | paper | CMH p |", "|---|---|---|---|---|"]
    for r in data.pooled.itertuples(index=False):
        lines.append(f"| {CAGE[r.cage]} | {hand_name(r.hand)} | {percent(r.ours, r.n)} | {percent(r.paper, r.paper_n)} "
                     f"| {p_text(r.p)} |")
    cells = data.cells
    corrected = cells["q"] < ALPHA
    lines += ["", f"Of the {len(cells)} success cells, {int((cells['p'] < ALPHA).sum())} differ from the paper's at "
              f"p < 0.05 by Fisher's exact test and {int(corrected.sum())} after Benjamini–Hochberg "
              f"({int((corrected & (cells['direction'] == 'below')).sum())} below the paper's, "
              f"{int((corrected & (cells['direction'] == 'above')).sum())} above; reports/table1.csv of commit "
              f"{data.run['git']['commit'][:7]}"
              f"{', uncommitted changes in the checkout' if data.run['git'].get('dirty') else ''}).",
              "", compact_reading(data.pooled)]
    if "motors_squeeze" in data.ablations:
        figures = ablation_figures("motors_squeeze", data.ablations["motors_squeeze"][0], data.paper)
        lines += ["", "Pooled over the articulated hands' cells, Table I's verdict (joints that hold the closed "
                  f"pose) is {figures['motors_squeeze_hands_baseline_reading']}: "
                  f"{figures['motors_squeeze_hands_baseline']}; the same grasps squeezed (closing joints driven "
                  "0.2 rad past their closed angles, `reports/ablations/motors_squeeze.csv`) are "
                  f"{figures['motors_squeeze_hands_variant_reading']}: {figures['motors_squeeze_hands_variant']}."]
    shake = shake_figures(data.folder, data.run["params"]["verify"], "reports/shake_sensitivity.md")
    lines += ["", f"The shake test: {shake['shake_setting']} (why: {shake['shake_choice']}).", "", end]
    return "\n".join(lines)
