"""Generated reports: every figure from the data (geocage.reporting.report), and the tests they
quote (geocage.reporting.stats) against scipy's and statsmodels' own examples."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from geocage.reporting import report
from geocage.reporting.stats import (against_paper, benjamini_hochberg, cmh, fisher_p, mcnemar_test, paired_tests,
                                     table_counts, verdict_counts)

ROOT = Path(__file__).resolve().parent.parent
FOLDERS = [ROOT / "reports", ROOT / "reports" / "extra"]


@pytest.mark.parametrize("folder", FOLDERS, ids=lambda f: f.name)
def test_committed_report_is_what_its_data_generate(folder):
    """README.md of each report folder, regenerated from the committed CSVs, byte for byte."""
    data = report.ReportData(folder)
    assert report.render(data) == (folder / "README.md").read_text(), \
        f"{folder}/README.md is not what its data give: run python -m geocage.reporting.report"


def test_readme_headline_is_what_table1_gives():
    data = report.ReportData(ROOT / "reports")
    text = (ROOT / "README.md").read_text()
    assert report.readme_headline(text), "README.md has no generated headline block"
    assert report.headline_is_current(text, data), \
        "README.md's headline drifted from reports/: run python -m geocage.reporting.report"


@pytest.mark.parametrize("row", range(8))
def test_a_changed_headline_figure_is_caught(row):
    """The check above fails when any one figure of the README's block is edited by hand."""
    data = report.ReportData(ROOT / "reports")
    text = (ROOT / "README.md").read_text()
    block = report.readme_headline(text)
    line = [line for line in block.splitlines() if line.startswith("| S")][row]
    for column in (3, 4, 5):  # ours, paper, CMH p
        figure = line.split("|")[column].strip()
        edited = text.replace(line, line.replace(f"| {figure} |", "| 12.3 % |", 1), 1)
        assert edited != text and not report.headline_is_current(edited, data), (line, figure)
    counts = text.replace(" after Benjamini", " after  Benjamini", 1)
    assert not report.headline_is_current(counts, data)


def test_a_template_cannot_quote_a_figure_that_is_not_computed():
    data = report.ReportData(ROOT / "reports")
    with pytest.raises(KeyError, match="no figure named 'hexapus_mean_by_hand'"):
        report.render(data, "# T\n\n${hexapus_mean_by_hand}\n")


def test_cells_are_counted_and_tested_as_the_paper_gives_them():
    table = pd.read_csv(ROOT / "reports" / "table1.csv")
    results = pd.read_csv(ROOT / "reports" / "results.csv")
    grasps = results[results["hand"].notna()]
    counts = table_counts(table)
    from_rows = verdict_counts(grasps, "passed")
    merged = counts.merge(from_rows, on=["hand", "cage", "object", "scale"])
    assert len(merged) == len(counts) == 96 and (merged["ours_x"] == merged["ours_y"]).all()
    paper = pd.read_csv(ROOT / "data" / "paper" / "table1.csv")
    cells = against_paper(counts, paper)
    assert (cells["paper_n"] == 10).all() and len(cells) == 96
    cup = cells[(cells.hand == "hexapus") & (cells.object == "cup") & (cells.scale == 8)].iloc[0]
    assert cup.paper == 6 and cup.p == pytest.approx(fisher_p(cup.ours, cup.n, 6, 10))


def test_fisher_and_benjamini_hochberg():
    from scipy.stats import fisher_exact

    assert fisher_p(0, 10, 5, 10) == pytest.approx(fisher_exact([[0, 10], [5, 5]]).pvalue) == pytest.approx(0.0325,
                                                                                                          abs=1e-4)
    assert fisher_p(5, 10, 5, 10) == 1
    p = np.array([0.01, 0.04, 0.03, 0.005, np.nan])
    q = benjamini_hochberg(p)
    assert np.isnan(q[-1])  # BH by hand on the four finite values: q_(i) = min_j>=i p_(j) m / j
    assert q[:4] == pytest.approx([0.02, 0.04, 0.04, 0.02])


def test_cmh_and_mcnemar():
    # odds ratio 1 in every stratum: no association
    same = [np.array([[5, 5], [5, 5]]), np.array([[2, 8], [2, 8]])]
    p, odds = cmh(same)
    assert p > 0.5 and odds == pytest.approx(1.0)  # (the continuity correction keeps p below 1)
    strong = [np.array([[9, 1], [2, 8]]), np.array([[8, 2], [1, 9]])]
    assert cmh(strong)[0] < 0.01 and cmh(strong)[1] > 10
    assert np.isnan(cmh([np.array([[10, 0], [10, 0]])])[0])  # nothing varies: no test
    a = np.array([1, 1, 1, 1, 1, 1, 0, 0, 0, 0], bool)
    b = np.array([0, 0, 0, 0, 0, 0, 0, 0, 0, 0], bool)
    test = mcnemar_test(a, b)
    assert (test["a_only"], test["b_only"]) == (6, 0) and test["p"] == pytest.approx(2 * 0.5 ** 6)
    assert mcnemar_test(a, a)["p"] == 1.0
    frame = pd.DataFrame({"hand": ["x"] * 10 + ["y"] * 10, "cage": "S2", "a": np.r_[a, a], "b": np.r_[b, a]})
    tests = paired_tests(frame, "a", "b").set_index("hand")
    assert tests.loc["y", "p"] == 1.0 and tests.loc["all", "a_only"] == 6


def test_a_blank_verdict_is_an_error_not_a_pass(tmp_path):
    import shutil

    folder = tmp_path / "reports"
    folder.mkdir()
    for name in ("run.json", "results.csv", "table1.csv"):
        shutil.copy(ROOT / "reports" / name, folder / name)
    (folder / "hosts").mkdir()
    (folder / "hosts" / "other.json").write_text('{"description": "x"}')
    (folder / "hosts" / "other.csv").write_text("object,scale,sample,hand,cage,passed\ncup,1,1,net,S2,\n"
                                                "cup,1,2,net,S2,True\n")
    with pytest.raises(ValueError, match="other.csv, column 'passed': expected True/False"):
        report.ReportData(folder)
    with pytest.raises(ValueError, match="expected True/False"):
        mcnemar_test(np.array(["False", "True"]), np.array([True, True]))
