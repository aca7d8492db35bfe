"""The whole pipeline on a small configuration, and the reports checked against verify, cell by cell."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import run_pipeline, stage_counts, write_params
from scipy.stats import binomtest

from geocage.reporting.recording import recording_entities
from geocage.reporting.tables import render_latex_table

SMALL = {"verify": {"motions": 3}, "certify": {"max_checks": 3000, "energy_checks": 1000}, "decompose": {"max_faces": 2000, "mcts_iterations": 40, "resolution": 1000},
         "hands": {"S2": ["hexapus"], "S1": ["net"]}}
HAND = {"S2": "hexapus", "S1": "net"}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("e2e")
    params = write_params(tmp, ["cup", "dumbbells"], samples=2, scales=(1,), extra=SMALL)
    store, reports = tmp / "derived", tmp / "reports"
    assert run_pipeline(params, store, reports=reports) == 0
    return {"params": params, "store": store, "reports": reports}


def _verify_results(store: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((store / "verify").glob("*/result.json"))]


def test_results_csv_holds_every_verify_result(run):
    results = pd.read_csv(run["reports"] / "results.csv")
    verifies = _verify_results(run["store"])
    assert len(verifies) == 2 * 2 * 2  # objects x samples x cages (one hand each)
    for v in verifies:
        row = results[(results["object"] == v["object"]) & (results["sample"] == v["sample"])
                      & (results["hand"] == v["hand"]) & (results["cage"] == v["cage"])]
        assert len(row) == 1
        assert bool(row["passed"].iloc[0]) == v["passed"]
        assert row["contact_steps"].iloc[0] == v["contact_steps"]
    for column in ("object", "scale", "sample", "hand", "cage", "sphere_score_pi", "winding_pi", "winding_paper_pi",
                   "passed", "verify_key", "entity"):
        assert column in results.columns
    # every row leads back to its artefact and its entity in the object's recording
    for _, row in results.iterrows():
        result = json.loads((run["store"] / "verify" / row["verify_key"] / "result.json").read_text())
        assert (result["object"], result["sample"], result["hand"], result["cage"]) == \
            (row["object"], row["sample"], row["hand"], row["cage"])
        assert row["entity"] == f"verify/k{row['sample']:02d}/s{row['scale']:g}/{row['hand']}/{row['cage']}"
        entities = recording_entities(run["reports"] / "recordings" / f"{row['object']}.rrd")
        assert any(e.startswith("/" + row["entity"] + "/") for e in entities)


def test_results_csv_holds_every_certificate_and_the_agreement_report_counts_them(run):
    results = pd.read_csv(run["reports"] / "results.csv", keep_default_na=False)
    certificates = sorted((run["store"] / "certify").glob("*/certificate.json"))
    assert len(certificates) == 2 * 2 * 2
    for path in certificates:
        c = json.loads(path.read_text())
        assert c["outcome"] in ("escaped", "no_escape_found")
        assert (c["path"] is None) == (c["outcome"] == "no_escape_found") == (c["lift"] is None)
        row = results[(results["object"] == c["object"]) & (results["sample"] == c["sample"])
                      & (results["hand"] == c["hand"]) & (results["cage"] == c["cage"])]
        assert len(row) == 1 and row["certificate"].iloc[0] == c["outcome"]
        assert row["certify_key"].iloc[0] == path.parent.name
        if c["lift"] is not None:
            assert float(row["escape_lift"].iloc[0]) == pytest.approx(c["lift"], rel=1e-5, abs=1e-9)
        assert "search_time" not in c  # wall times go to meta.json only
    report = (run["reports"] / "certificate.md").read_text()
    grasps = results[results["hand"] != ""]
    for hand, cage in {("hexapus", "S2"), ("net", "S1")}:
        line = next(line for line in report.splitlines() if line.startswith(f"| {hand} | {cage} |"))
        cells = [cell.strip() for cell in line.strip("|").split("|")]
        group = grasps[(grasps["hand"] == hand) & (grasps["cage"] == cage)]
        passed, escaped = group["passed"].astype(str) == "True", group["certificate"] == "escaped"
        assert [int(x) for x in cells[2:7]] == [len(group), int((passed & ~escaped).sum()),
                                                int((passed & escaped).sum()), int((~passed & escaped).sum()),
                                                int((~passed & ~escaped).sum())]
    assert (run["reports"] / "certificate.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    cup = recording_entities(run["reports"] / "recordings" / "cup.rrd")
    assert any(e.startswith("/certify/k01/s1/hexapus/S2/object") for e in cup)
    assert any(e.startswith("/certify/k01/s1/hexapus/S2/hand_links") for e in cup)


def test_table1_cells_match_the_verify_and_score_results(run):
    table = pd.read_csv(run["reports"] / "table1.csv")
    verifies = _verify_results(run["store"])
    scores = {}
    for meta_path in (run["store"] / "scores").glob("*/meta.json"):
        meta = json.loads(meta_path.read_text())
        scores[(meta["label"]["object"], meta["label"]["sample"])] = meta["summary"]
    tex = (run["reports"] / "table1.tex").read_text()
    for obj in ("cup", "dumbbells"):
        row = table[table["object"] == obj].iloc[0]
        sphere = [scores[(obj, k)]["best_sphere_score_pi"] for k in (1, 2)]
        winding = [scores[(obj, k)]["best_winding_pi"] for k in (1, 2)]
        assert math.isclose(row["sphere_score_pi_mean"], np.mean(sphere), rel_tol=1e-5)
        assert math.isclose(row["sphere_score_pi_std"], np.std(sphere, ddof=1), rel_tol=1e-4, abs_tol=1e-6)
        assert math.isclose(row["winding_pi_mean"], np.mean(winding), rel_tol=1e-5)
        for cage in ("S2", "S1"):
            runs = [v["passed"] for v in verifies if v["object"] == obj and v["cage"] == cage]
            rate = sum(runs) / len(runs)
            column = f"{HAND[cage]}_{cage}"
            assert math.isclose(row[column], rate)
            interval = binomtest(sum(runs), len(runs)).proportion_ci(method="wilson")
            assert math.isclose(row[f"{column}_ci_low"], interval.low, abs_tol=1e-5)  # 6 digits in the CSV
            assert math.isclose(row[f"{column}_ci_high"], interval.high, abs_tol=1e-5)
        # the two halves of the LaTeX table: sphere caging, then circle caging
        halves = tex.split(r"\begin{tabular}")[1:]
        assert len(halves) == 2 and "Sphere caging" in halves[0] and "Circle caging" in halves[1]
        for half, cage, score in ((halves[0], "S2", sphere), (halves[1], "S1", winding)):
            line = next(l for l in half.splitlines() if l.startswith(obj.capitalize() + " & 1 &"))
            cells = [c.strip() for c in line.rstrip("\\ ").split("&")]
            assert cells[2] == f"{np.mean(score):.2f} +- {np.std(score, ddof=1):.2f}"
            rate = sum(v["passed"] for v in verifies if v["object"] == obj and v["cage"] == cage) / 2
            assert cells[-1] == f"{100 * rate:.0f}"


def test_latex_table_is_a_complete_table_that_compiles_and_fits_a_two_column_page(run, tmp_path):
    tex = (run["reports"] / "table1.tex").read_text()
    body = tex[tex.index(r"\begin{table*}"):]
    assert body.rstrip().endswith(r"\end{table*}")
    assert r"\caption{" in body and r"\label{tab:table1}" in body and r"\toprule" in body
    assert "$K = 2$" in body and "sample standard deviation" in body and r"\sigma = 0.01" in body
    for half in body.split(r"\begin{tabular}")[1:]:
        spec = half[1:half.index("}\n")]
        columns = spec.count("S[") + spec.split()[0].count("l")
        for line in half.splitlines():
            if line.endswith(r"\\") and "multicolumn" not in line:
                assert line.count("&") == columns - 1, line
    # real pdflatex, in a two-column article, then pdftoppm: make test installs both
    log = render_latex_table(tex, tmp_path / "table1.png")
    assert "Overfull \\hbox" not in log and "Output written on doc.pdf" in log
    from PIL import Image

    with Image.open(tmp_path / "table1.png") as image:
        width, height = image.size
    assert 300 < width < 1400 and height > 200
    # the run rendered the same table into the reports
    assert (run["reports"] / "table1.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_rerun_computes_nothing_and_formatting_recomputes_only_aggregate(run, capsys):
    capsys.readouterr()
    assert run_pipeline(run["params"], run["store"], reports=run["reports"]) == 0
    counts = stage_counts(capsys.readouterr().out)
    assert all(computed == 0 for computed, _ in counts.values()), counts
    assert run_pipeline(run["params"], run["store"], "-P", "aggregate.decimals=3", reports=run["reports"]) == 0
    counts = stage_counts(capsys.readouterr().out)
    assert counts.pop("aggregate") == (1, 0)
    assert all(computed == 0 for computed, _ in counts.values()), counts
    assert "\\pm" in (run["reports"] / "table1.tex").read_text()


def test_plots_and_recordings_hold_the_outcome(run):
    for name in ("success_by_scale.png", "paper_comparison.png"):
        assert (run["reports"] / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    entities = recording_entities(run["reports"] / "recordings" / "aggregate.rrd")
    assert {"/aggregate/table1", "/aggregate/success_by_scale", "/aggregate/paper_comparison"} <= entities
    cup = recording_entities(run["reports"] / "recordings" / "cup.rrd")
    assert any(e.startswith("/verify/k01/s1/hexapus/S2/object") for e in cup)
    assert any(e.startswith("/verify/k01/s1/net/S1/hand") for e in cup)
    assert any(e.startswith("/decompose/parts/") for e in cup)
    assert "/synthesize/k01/s1/net/S1/net" in cup


def test_every_recording_follows_the_id_rule(run):
    """geocage.reporting.entities: application id geocage, recording id the object (or aggregate),
    for the task recordings and the merged files alike."""
    from rerun.chunk import RrdReader

    merged = sorted((run["reports"] / "recordings").glob("*.rrd"))
    assert {p.stem for p in merged} == {"cup", "dumbbells", "aggregate"}
    for path in merged:
        [entry] = RrdReader(path).recordings()
        assert (entry.application_id, entry.recording_id) == ("geocage", path.stem), path
    for meta_path in sorted(run["store"].glob("*/[0-9a-f]*/meta.json"))[:40]:
        meta = json.loads(meta_path.read_text())
        [entry] = RrdReader(meta_path.with_name("recording.rrd")).recordings()
        assert (entry.application_id, entry.recording_id) == ("geocage", meta["label"].get("object", "aggregate"))


def test_success_plot_has_wilson_bars_and_the_papers_values(tmp_path):
    """The plot's data: per hand a point and a Wilson interval at every categorical scale,
    and a hollow marker for the paper's value beside it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from geocage.reporting import tables as reports

    results = pd.DataFrame([{"object": "cup", "scale": s, "sample": k, "hand": h, "cage": "S2", "passed": p,
                             "sphere_score_pi": 1.0, "winding_pi": 2.0, "winding_paper_pi": 1.9}
                            for s in (1.0, 4.0) for k in range(4) for h, p in (("net", k < 3), ("hexapus", k < 1))])
    table = reports.table1(results, ["cup"])
    paper = pd.DataFrame({"object": ["cup", "cup"], "scale": [1, 4], "net_S2": [1.0, 0.5], "hexapus_S2": [1.0, 0.0]})
    figures = []
    real_savefig = plt.Figure.savefig
    plt.Figure.savefig = lambda fig, *a, **k: (figures.append(fig), real_savefig(fig, *a, **k))
    try:
        reports.plot_success_by_scale(table, tmp_path / "plot.png", paper)
    finally:
        plt.Figure.savefig = real_savefig
    ax = figures[0].axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["1", "4"]  # categorical
    bars = [c for c in ax.containers if isinstance(c, matplotlib.container.ErrorbarContainer)]
    assert len(bars) == 2  # one per hand
    net = bars[0].lines[0].get_ydata()
    assert np.allclose(net, [75, 75])
    low, high = binomtest(3, 4).proportion_ci(method="wilson")
    segments = bars[0].lines[2][0].get_segments()
    assert np.allclose([segments[0][0][1], segments[0][1][1]], [100 * low, 100 * high])
    hollow = [c for c in ax.collections if c.get_offsets().shape[0] == 2]
    assert any(np.allclose(c.get_offsets()[:, 1], [100, 50]) for c in hollow)  # the paper's net values
    assert "n = 4 per point" in " ".join(t.get_text() for t in figures[0].legends[0].get_texts())


def test_replicate_shakes_keep_table_one_and_count_the_passes(run, tmp_path, capsys):
    """verify.replicates: 2 reuses every cached task (replicate 1 is the same task), adds one
    shake per grasp with its own seed, and leaves Table I's verdicts as they were."""
    reports = tmp_path / "reports"
    assert run_pipeline(run["params"], run["store"], "-Pverify.replicates=2", reports=reports) == 0
    counts = stage_counts(capsys.readouterr().out)
    assert counts["verify"] == (8, 8) and counts["synthesize"] == (0, 8) and counts["certify"] == (0, 8)
    single = pd.read_csv(run["reports"] / "results.csv")
    double = pd.read_csv(reports / "results.csv")
    assert {"shakes", "shake_passes"} <= set(double.columns) and "shakes" not in single.columns
    pd.testing.assert_frame_equal(double.drop(columns=["shakes", "shake_passes"]), single)
    shakes = pd.read_csv(reports / "replicates.csv")
    assert len(shakes) == 16 and sorted(shakes["replicate"].unique()) == [1, 2]
    assert shakes["verify_key"].nunique() == 16
    first = shakes[shakes["replicate"] == 1].merge(single, on=["object", "scale", "sample", "hand", "cage"])
    assert (first["passed_x"] == first["passed_y"]).all() and (first["verify_key_x"] == first["verify_key_y"]).all()
    grasped = double[double["hand"].notna()]
    per_grasp = shakes.groupby(["object", "scale", "sample", "hand", "cage"])["passed"].sum()
    assert (grasped.set_index(["object", "scale", "sample", "hand", "cage"])["shake_passes"]
            == per_grasp.reindex(grasped.set_index(["object", "scale", "sample", "hand", "cage"]).index)).all()
    assert "Replicate shakes" in (reports / "replicates.md").read_text()


def test_no_recordings_publishes_the_tables_and_merges_nothing(run, tmp_path):
    reports = tmp_path / "reports"
    assert run_pipeline(run["params"], run["store"], "--no-recordings", reports=reports) == 0
    assert (reports / "results.csv").read_bytes() == (run["reports"] / "results.csv").read_bytes()
    assert not (reports / "recordings").exists() and (run["reports"] / "recordings").is_dir()
