"""The whole pipeline on a small configuration, and the reports checked against verify, cell by cell."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import run_pipeline, stage_counts, write_params
from geocage.recording import recording_entities
from stages.aggregate import wilson_interval

SMALL = {"verify": {"motions": 3}, "decompose": {"max_faces": 2000, "mcts_iterations": 40, "resolution": 1000},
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
    for column in ("object", "scale", "sample", "hand", "cage", "sphere_score_pi", "winding_pi", "passed"):
        assert column in results.columns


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
        assert math.isclose(row["sphere_score_pi_std"], np.std(sphere), rel_tol=1e-4, abs_tol=1e-6)
        assert math.isclose(row["winding_pi_mean"], np.mean(winding), rel_tol=1e-5)
        for cage in ("S2", "S1"):
            runs = [v["passed"] for v in verifies if v["object"] == obj and v["cage"] == cage]
            rate = sum(runs) / len(runs)
            column = f"{HAND[cage]}_{cage}"
            assert math.isclose(row[column], rate)
            low, high = wilson_interval(sum(runs), len(runs))
            assert math.isclose(row[f"{column}_ci_low"], low, abs_tol=1e-5)
            assert math.isclose(row[f"{column}_ci_high"], high, abs_tol=1e-5)
        line = next(l for l in tex.splitlines() if l.startswith(obj.capitalize() + " & 1 &"))
        cells = [c.strip() for c in line.rstrip("\\ ").split("&")]
        assert cells[2] == f"${np.mean(sphere):.2f} \\pm {np.std(sphere):.2f}$"
        s2_rate = sum(v["passed"] for v in verifies if v["object"] == obj and v["cage"] == "S2") / 2
        s1_rate = sum(v["passed"] for v in verifies if v["object"] == obj and v["cage"] == "S1") / 2
        assert cells[3] == f"{100 * s2_rate:.0f}\\%" and cells[5] == f"{100 * s1_rate:.0f}\\%"


def test_latex_table_parses_and_compiles(run, tmp_path):
    tex = (run["reports"] / "table1.tex").read_text()
    assert tex.startswith(r"\begin{tabular}") and tex.rstrip().endswith(r"\end{tabular}")
    spec = tex.splitlines()[0][len(r"\begin{tabular}{"):-1]
    for line in tex.splitlines():
        if line.endswith(r"\\") and "multicolumn" not in line:
            assert line.count("&") == len(spec) - 1, line
    latex = shutil.which("pdflatex")
    if latex:  # a real LaTeX run where one is installed
        doc = tmp_path / "doc.tex"
        doc.write_text("\\documentclass{article}\n\\usepackage{booktabs}\n\\usepackage{amssymb}\n"
                       "\\begin{document}\n\\input{" + str(run["reports"] / "table1.tex") + "}\n\\end{document}\n")
        result = subprocess.run([latex, "-interaction=nonstopmode", "-halt-on-error", doc.name],
                                cwd=tmp_path, capture_output=True, text=True, timeout=120)
        assert result.returncode == 0, result.stdout[-2000:]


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
