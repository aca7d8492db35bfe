"""The noise sweep's report, from its tables alone (geocage/workflow/noise_sweep.py wrote them).

    python -m geocage.reporting.noise_report [REPORTS/noise]

Reads ``meshes.csv``, ``scores.csv``, ``grasps.csv`` and ``sweep.json`` of the folder and writes
``noise.md`` and its plots ``noise_success.png`` (success against sigma per hand and cage, 95 %
Wilson bands, the scan variants beside) and ``noise_geometry.png`` (S and W of the chosen balls
and the genus of the remeshes against sigma, per object). ``noise_meshes.png`` (one
reconstruction of each kind beside the original) is drawn by benchmarks/noise_sweep.py from
the store and only linked here.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from geocage.reporting.report_sections import LABELS
from geocage.reporting.tables import HAND_COLOURS, _pyplot, rates

UNSEEN_MM = 10.0  # a scan's chosen centre this far from every scan point lies on invented surface
HAND_ORDER = ("net", "hexapus", "two_finger", "schunk_sdh", "anthropomorphic")
OBJECT_ORDER = ("dumbbells", "pony", "cup", "bunny")
PAPER_SIGMA = 0.01  # the paper's noise, Table I's (params.yaml's noise.sigma)


def load(folder: Path) -> dict:
    folder = Path(folder)
    missing = [n for n in ("meshes.csv", "scores.csv", "grasps.csv", "sweep.json") if not (folder / n).is_file()]
    if missing:
        raise FileNotFoundError(f"{folder}: no {', '.join(missing)} (run benchmarks/noise_sweep.py first)")
    data = {name: pd.read_csv(folder / f"{name}.csv") for name in ("meshes", "scores", "grasps")}
    data["sweep"] = json.loads((folder / "sweep.json").read_text())
    table1 = folder.parent / "results.csv"  # Table I's run, when the sweep's folder sits in its reports
    data["table1"] = pd.read_csv(table1) if table1.is_file() else None
    return data


def variant_label(meshes: pd.DataFrame, variant: str) -> str:
    """``uniform 1 %`` or ``scan, 4 views``: what the variant's noise was."""
    row = meshes[meshes["variant"] == variant].iloc[0]
    if row["model"] == "scan":
        views = int(row["views"])
        return f"scan, {views} view{'s' if views != 1 else ''}"
    return f"uniform {100 * row['sigma']:g} %"


def _variants(meshes: pd.DataFrame) -> list[str]:
    """Uniform variants by sigma, then scans by decreasing view count."""
    first = meshes.drop_duplicates("variant")
    uniform = first[first["model"] == "uniform"].sort_values("sigma")["variant"].tolist()
    scans = first[first["model"] == "scan"].sort_values("views", ascending=False)["variant"].tolist()
    return uniform + scans


def _ordered_cells(grasps: pd.DataFrame) -> list[tuple[str, str]]:
    cells = grasps[["cage", "hand"]].drop_duplicates()
    order = {h: i for i, h in enumerate(HAND_ORDER)}
    return sorted(map(tuple, cells.to_numpy()), key=lambda c: (c[0] != "S2", order.get(c[1], 99), c[1]))


def success_table(data: dict) -> str:
    """Markdown: success per hand and cage (rows) and variant (columns), with Wilson intervals."""
    grasps, meshes = data["grasps"], data["meshes"]
    table = rates(grasps, ["variant", "cage", "hand"], "passed").set_index(["variant", "cage", "hand"])
    variants = _variants(meshes)
    lines = ["| cage | hand | " + " | ".join(variant_label(meshes, v) for v in variants) + " |",
             "|---|---|" + "---|" * len(variants)]
    for cage, hand in _ordered_cells(grasps):
        cells = []
        for v in variants:
            if (v, cage, hand) in table.index:
                r = table.loc[(v, cage, hand)]
                cells.append(f"{100 * r['rate']:.0f} % ({100 * r['low']:.0f}–{100 * r['high']:.0f}), n {int(r['n'])}")
            else:
                cells.append("–")
        lines.append(f"| {cage} | {hand} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table1_agreement(data: dict) -> str:
    """A sentence: how many verdicts of the sigma = 1 % variant (the paper's noise, the default
    run's first samples) differ from those of Table I's ``results.csv`` for the same grasps;
    empty without that file or that variant."""
    meshes, grasps, table1 = data["meshes"], data["grasps"], data.get("table1")
    paper = meshes[(meshes["model"] == "uniform") & (meshes["sigma"] == PAPER_SIGMA)]["variant"].unique()
    if table1 is None or len(paper) != 1:
        return ""
    ours = grasps[grasps["variant"] == paper[0]][LABELS + ["passed"]]
    paired = ours.merge(table1[LABELS + ["passed"]], on=LABELS, suffixes=("", "_table1"), validate="one_to_one")
    differ = int((paired["passed"] != paired["passed_table1"]).sum())
    if differ == 0:
        return (f"Uniform 1 % is the default run's noise: its {len(paired)} verdicts are those of Table I's "
                "`results.csv` for the same grasps.")
    return (f"Uniform 1 % is the default run's noise: {differ} of {len(paired)} of its verdicts differ from those of "
            "Table I's `results.csv` for the same grasps (that run was made on another host or at other code; "
            "reports/README.md pairs hosts).")


def half_success(data: dict) -> pd.DataFrame:
    """Per hand and cage: success at sigma = 0 and 1 %, the first swept sigma at which success is
    below half of sigma = 0's (NaN: not within the sweep's largest sigma), and success with each
    scan variant. Columns cage, hand, zero, one, half_at (a fraction of the radius), the
    previous sigma (``above_at``: the last at or above half), and ``scan_<views>`` rates."""
    grasps, meshes = data["grasps"], data["meshes"]
    table = rates(grasps, ["variant", "cage", "hand"], "passed").set_index(["variant", "cage", "hand"])
    first = meshes.drop_duplicates("variant").set_index("variant")
    uniform = first[first["model"] == "uniform"].sort_values("sigma")
    scans = first[first["model"] == "scan"].sort_values("views", ascending=False)
    rows = []
    for cage, hand in _ordered_cells(grasps):
        rate = {v: table.loc[(v, cage, hand), "rate"] for v in first.index if (v, cage, hand) in table.index}
        sigmas = [(float(uniform.loc[v, "sigma"]), rate[v]) for v in uniform.index if v in rate]
        zero = next((r for sigma, r in sigmas if sigma == 0), np.nan)
        below = [sigma for sigma, r in sigmas if sigma > 0 and r < zero / 2]
        half_at = min(below) if below else np.nan
        above = [sigma for sigma, _ in sigmas if sigma < half_at] if below else []
        row = {"cage": cage, "hand": hand, "zero": zero, "one": next((r for sg, r in sigmas if sg == PAPER_SIGMA), np.nan),
               "half_at": half_at, "above_at": max(above) if above else np.nan,
               "largest": max(sg for sg, _ in sigmas) if sigmas else np.nan}
        for v in scans.index:
            row[f"scan_{int(scans.loc[v, 'views'])}"] = rate.get(v, np.nan)
        rows.append(row)
    return pd.DataFrame(rows)


def headline_table(data: dict) -> str:
    """Markdown for the README: per hand and cage, success without noise and with the paper's, the
    sigma at which it falls below half of sigma = 0's, and success with each scan variant."""
    frame = half_success(data)
    scans = [c for c in frame.columns if c.startswith("scan_")]
    percent = lambda r: "–" if pd.isna(r) else f"{100 * r:.0f} %"  # noqa: E731
    head = ["cage", "hand", "σ = 0", "σ = 1 % (the paper's)", "below half of σ = 0 at"]
    head += [f"scan, {c.split('_')[1]} view{'s' if c != 'scan_1' else ''}" for c in scans]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in frame.to_dict("records"):
        if pd.isna(row["half_at"]):
            half = f"not within {100 * row['largest']:g} %"
        else:
            half = f"σ = {100 * row['half_at']:g} % (≥ half at {100 * row['above_at']:g} %)"
        cells = [row["cage"], row["hand"], percent(row["zero"]), percent(row["one"]), half]
        cells += [percent(row[c]) for c in scans]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def mesh_table(data: dict) -> str:
    """Markdown: per object and variant, reconstructions that succeeded, and the genus range of the
    Poisson surfaces and of the remeshes."""
    meshes = data["meshes"]
    variants = _variants(meshes)
    lines = ["| object | " + " | ".join(variant_label(meshes, v) for v in variants) + " |",
             "|---|" + "---|" * len(variants)]
    objects = [o for o in OBJECT_ORDER if o in set(meshes["object"])] + sorted(set(meshes["object"]) - set(OBJECT_ORDER))
    for obj in objects:
        cells = []
        for v in variants:
            rows = meshes[(meshes["variant"] == v) & (meshes["object"] == obj)]
            ok = rows[rows["status"] == "ok"]
            genus = ok["genus"].dropna().astype(int)
            span = "–" if genus.empty else f"{genus.min()}" if genus.min() == genus.max() else f"{genus.min()}–{genus.max()}"
            cells.append(f"{len(ok)}/{len(rows)} closed, genus {span}")
        lines.append(f"| {obj} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def failure_list(data: dict) -> str:
    failed = data["meshes"][data["meshes"]["status"] != "ok"]
    if failed.empty:
        return "Every reconstruction of every variant was closed and manifold."
    lines = []
    for row in failed.itertuples(index=False):
        reason = row.reason if isinstance(row.reason, str) and row.reason else "(no message recorded)"
        lines.append(f"- {variant_label(data['meshes'], row.variant)}, {row.object} sample {row.sample}: {reason}")
    return "\n".join(lines)


def scores_table(data: dict) -> str:
    """Markdown: per object and variant, the mean S of the best S^2 ball and W of the best S^1
    ball (units of pi) over samples and scales."""
    scores, meshes = data["scores"], data["meshes"]
    variants = _variants(meshes)
    lines = ["| object | measure | " + " | ".join(variant_label(meshes, v) for v in variants) + " |",
             "|---|---|" + "---|" * len(variants)]
    for obj in [o for o in OBJECT_ORDER if o in set(scores["object"])]:
        for column, name in (("sphere_score_pi", "S/π"), ("winding_pi", "W/π")):
            cells = []
            for v in variants:
                values = scores[(scores["variant"] == v) & (scores["object"] == obj)][column]
                cells.append("–" if values.empty else f"{values.mean():.2f}")
            lines.append(f"| {obj} | {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def unseen_table(data: dict) -> str:
    """Markdown: per scan variant and object, the chosen centres more than UNSEEN_MM from any
    scan point (on surface Poisson invented)."""
    scores, meshes = data["scores"], data["meshes"]
    scans = [v for v in _variants(meshes) if v in set(scores.dropna(subset=["sphere_unseen_mm"])["variant"])]
    if not scans:
        return "No scan variant was run."
    lines = ["| variant | object | S² centres on invented surface | S¹ centres on invented surface |", "|---|---|---|---|"]
    for v in scans:
        for obj in [o for o in OBJECT_ORDER if o in set(scores["object"])]:
            rows = scores[(scores["variant"] == v) & (scores["object"] == obj)]
            if rows.empty:
                continue
            cells = [f"{int((rows[c] > UNSEEN_MM).sum())} of {len(rows)}" for c in ("sphere_unseen_mm", "circle_unseen_mm")]
            lines.append(f"| {variant_label(meshes, v)} | {obj} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_success(data: dict, path: Path) -> None:
    """Success against sigma per hand (one panel per cage), Wilson bands; scans at the right."""
    plt = _pyplot()
    grasps, meshes = data["grasps"], data["meshes"]
    variants = _variants(meshes)
    uniform = [v for v in variants if not variant_label(meshes, v).startswith("scan")]
    table = rates(grasps, ["variant", "cage", "hand"], "passed")
    figure, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, cage in zip(axes, ("S2", "S1")):
        for hand in [h for c, h in _ordered_cells(grasps) if c == cage]:
            rows = table[(table["cage"] == cage) & (table["hand"] == hand)].set_index("variant")
            xs = [i for i, v in enumerate(variants) if v in rows.index]
            present = [v for v in variants if v in rows.index]
            colour = HAND_COLOURS.get(hand)
            line = [(x, v) for x, v in zip(xs, present) if v in uniform]
            if line:
                lx, lv = zip(*line)
                ax.plot(lx, 100 * rows.loc[list(lv), "rate"], "-o", color=colour, label=hand, ms=4)
                ax.fill_between(lx, 100 * rows.loc[list(lv), "low"], 100 * rows.loc[list(lv), "high"],
                                color=colour, alpha=0.12)
            for x, v in zip(xs, present):
                if v not in uniform:
                    r = rows.loc[v]
                    ax.errorbar([x], [100 * r["rate"]], yerr=[[100 * (r["rate"] - r["low"])], [100 * (r["high"] - r["rate"])]],
                                fmt="s", color=colour, ms=5, capsize=3)
        ax.set_xticks(range(len(variants)), [variant_label(meshes, v) for v in variants], rotation=30, ha="right")
        ax.set_title(f"{cage}: success against noise (95 % Wilson)")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower left")
    axes[0].set_ylabel("grasps that pass the shake test, %")
    figure.tight_layout()
    figure.savefig(path, dpi=120, metadata={"Software": None})
    plt.close(figure)


def plot_geometry(data: dict, path: Path) -> None:
    """Mean S/pi, W/pi of the chosen balls and the mean remesh genus against the variant, per object:
    a line through the uniform variants, the scans as squares beside it (another kind of noise)."""
    plt = _pyplot()
    scores, meshes = data["scores"], data["meshes"]
    variants = _variants(meshes)
    labels = [variant_label(meshes, v) for v in variants]
    scan = [label.startswith("scan") for label in labels]
    figure, axes = plt.subplots(1, 3, figsize=(14, 4))
    objects = [o for o in OBJECT_ORDER if o in set(meshes["object"])]
    for i, obj in enumerate(objects):
        colour = f"C{i}"
        for ax, column, frame in ((axes[0], "sphere_score_pi", scores), (axes[1], "winding_pi", scores),
                                  (axes[2], "genus", meshes)):
            values = [frame[(frame["variant"] == v) & (frame["object"] == obj)][column].mean() for v in variants]
            line = [(x, y) for x, (y, s) in enumerate(zip(values, scan)) if not s]
            dots = [(x, y) for x, (y, s) in enumerate(zip(values, scan)) if s]
            if line:
                ax.plot(*zip(*line), "-o", ms=4, color=colour, label=obj)
            if dots:
                ax.plot(*zip(*dots), "s", ms=5, color=colour, label=None if line else obj)
    for ax, title in zip(axes, ("S of the best S² ball / π", "W of the best S¹ ball / π", "genus of the remesh (mean)")):
        ax.set_xticks(range(len(variants)), labels, rotation=30, ha="right")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=120, metadata={"Software": None})
    plt.close(figure)


def _commit(sweep: dict) -> str:
    commit = sweep.get("commit")
    if isinstance(commit, dict):
        return f"{commit.get('commit', '?')[:7]}{' with uncommitted changes' if commit.get('dirty') else ''}"
    return str(commit or "?")[:7]


def _walls(sweep: dict) -> str:
    parts = [f"{name} {entry['wall_s'] / 60:.1f} min" for name, entry in sweep.get("variants", {}).items()
             if "wall_s" in entry]
    if not parts:
        return "not recorded"
    whole = sweep.get("last_run", [])
    if "last_run_wall_s" in sweep and set(whole) >= set(sweep.get("variants", {})):
        parts.append(f"the whole sweep run in one go {sweep['last_run_wall_s'] / 60:.1f} min "
                     "(benchmarks/results/bench_noise_sweep.csv)")
    return ", ".join(parts)


def _scope(data: dict) -> str:
    """What the sweep covered: K, the objects with their scales, the hands per cage."""
    meshes, scores, grasps = data["meshes"], data["scores"], data["grasps"]
    samples = int(meshes.groupby("object")["sample"].nunique().max()) if len(meshes) else 0
    objects = [o for o in OBJECT_ORDER if o in set(meshes["object"])] + sorted(set(meshes["object"]) - set(OBJECT_ORDER))
    scaled = [f"{o} ({', '.join(f'{s:g}' for s in sorted(scores[scores['object'] == o]['scale'].unique()))})"
              for o in objects]
    hands = "; ".join(f"{cage}: {', '.join(h for c, h in _ordered_cells(grasps) if c == cage)}" for cage in ("S2", "S1")
                      if (grasps["cage"] == cage).any())
    return f"K = {samples} noisy meshes per object; objects (scales): {', '.join(scaled)}; hands {hands}."


def render(data: dict) -> str:
    sweep, agreement = data["sweep"], table1_agreement(data)
    return "\n".join([
        "# Noise as sensors make it",
        "",
        f"From `{sweep.get('params', 'params/noise_sweep.yaml')}`, one run per variant on one store "
        f"(`benchmarks/noise_sweep.py`; regenerate this page with `python -m geocage.reporting.noise_report`). "
        f"{_scope(data)} "
        "Uniform: the paper's model (every vertex moved by uniform noise of at most σ of the bounding radius, the true "
        "normals kept). Scan: depth cameras around the object standing on a table, the Kinect noise model of Nguyen, "
        "Izadi and Lovell (2012), normals estimated per view and turned toward their camera (geocage/mesh/scan.py).",
        "",
        "## Success against noise",
        "",
        "Grasps that pass the shake test (replicate 1, Table I's verdict), with 95 % Wilson intervals. "
        "A sample whose reconstruction failed has no grasp: n counts what was tested.",
        "",
        success_table(data),
        "",
        *([agreement, ""] if agreement else []),
        "Where success falls to half of its noiseless value (the first swept σ below half of σ = 0's), and "
        "success with the scans:",
        "",
        headline_table(data),
        "",
        "![success against noise](noise_success.png)",
        "",
        "## The reconstructions",
        "",
        "Closed and manifold reconstructions of the samples, and the genus of the remeshes (the originals: "
        "dumbbells 0, pony 0, cup 1, bunny 0).",
        "",
        mesh_table(data),
        "",
        failure_list(data),
        "",
        "![one reconstruction of each kind](noise_meshes.png)",
        "",
        "## The chosen balls",
        "",
        "Mean over samples and scales of S (best S² ball) and W (best S¹ ball), in units of π.",
        "",
        scores_table(data),
        "",
        "![S, W and genus against noise](noise_geometry.png)",
        "",
        f"Where a scan's chosen centre lands: more than {UNSEEN_MM:g} mm from every scan point means on surface "
        "that no camera saw and Poisson invented (under the table, or behind the object in a 1-view scan).",
        "",
        unseen_table(data),
        "",
        f"Wall time per variant ({sweep.get('jobs', '?')} workers, commit {_commit(sweep)}): {_walls(sweep)}.",
        "",
    ])


def write(folder: Path) -> Path:
    """Render ``noise.md`` and its two plots into ``folder``; returns the page's path."""
    folder = Path(folder)
    data = load(folder)
    plot_success(data, folder / "noise_success.png")
    plot_geometry(data, folder / "noise_geometry.png")
    page = folder / "noise.md"
    page.write_text(render(data))
    return page


if __name__ == "__main__":
    print(write(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[2] / "reports" / "noise"))


def plot_meshes(rows: list, path: Path, ups: list[str]) -> None:
    """Shaded renders, one row per object: ``rows`` is [[(title, vertices (n, 3) or None, faces
    (m, 3))]], ``ups`` each row's up axis (``"+y"``), drawn upward."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    plt = _pyplot()
    columns = max(len(row) for row in rows)
    figure = plt.figure(figsize=(2.6 * columns, 2.7 * len(rows)))
    light = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    for r, (row, up) in enumerate(zip(rows, ups)):
        axis = {"x": 0, "y": 1, "z": 2}[up[1]]
        for c, (title, vertices, faces) in enumerate(row):
            ax = figure.add_subplot(len(rows), columns, r * columns + c + 1, projection="3d")
            ax.set_axis_off()
            ax.set_title(title, fontsize=8)
            if vertices is None:
                continue
            v = np.roll(np.asarray(vertices), 2 - axis, axis=1)  # the up axis becomes z
            if up[0] == "-":
                v[:, 2] *= -1
                v[:, 1] *= -1  # a half turn, not a mirror
            tri = v[np.asarray(faces)]
            normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
            shade = 0.35 + 0.65 * np.clip(normal @ light, 0, 1)
            ax.add_collection3d(Poly3DCollection(tri, facecolors=np.outer(shade, [0.55, 0.68, 0.85]), edgecolor="none"))
            ax.set_xlim(-1, 1), ax.set_ylim(-1, 1), ax.set_zlim(-1, 1)
            ax.set_box_aspect((1, 1, 1))
            ax.view_init(elev=20, azim=-60)
    figure.tight_layout()
    figure.savefig(path, dpi=100, metadata={"Software": None})
    plt.close(figure)
