"""The noise sweep on one tiny object: benchmarks/noise_sweep.py, geocage/workflow/noise_sweep.py and
geocage/reporting/noise_report.py."""

from __future__ import annotations

import subprocess
import sys

import pandas as pd
import pytest
import yaml
from conftest import ROOT, write_params

from geocage.reporting import noise_report
from geocage.workflow.params import ParamsError, load_params


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    folder = tmp_path_factory.mktemp("noise")
    params = write_params(folder, ["dumbbells"], scales=(4,), extra={
        "hands": {"S2": ["net"], "S1": ["net"]}, "noise": {"scan": {"width": 160, "height": 120}},
        "variants": {"sigma_0": ["noise.sigma=0"], "scan_4": ["noise.model=scan"],
                     "scan_1": ["noise.model=scan", "noise.scan.views=1"]}})
    reports = folder / "reports"
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "noise_sweep.py"), "--params", str(params),
                    "--store", str(folder / "store"), "--reports", str(reports), "--jobs", "1",
                    "--timings", str(folder / "timings.csv")],
                   check=True, cwd=ROOT, capture_output=True, text=True)
    return params, reports


def test_every_variant_is_reported_and_a_failed_scan_names_its_reason(sweep):
    _, reports = sweep
    timings = pd.read_csv(reports.parent / "timings.csv").set_index("variant")  # not benchmarks/results/
    assert list(timings.index) == ["sigma_0", "scan_4", "scan_1", "all"]
    assert timings.loc["scan_1", "failed"] == 1 and timings.loc["all", "failed"] == 1
    assert timings.loc["all", "computed"] == timings.loc[["sigma_0", "scan_4", "scan_1"], "computed"].sum() > 0
    meshes = pd.read_csv(reports / "meshes.csv")
    assert list(meshes["variant"]) == ["sigma_0", "scan_4", "scan_1"]
    by = meshes.set_index("variant")
    assert by.loc["sigma_0", "status"] == "ok" and by.loc["scan_4", "status"] == "ok"
    assert by.loc["scan_1", "status"] == "failed" and "does not enclose the object" in by.loc["scan_1", "reason"]
    grasps = pd.read_csv(reports / "grasps.csv")
    assert set(grasps["variant"]) == {"sigma_0", "scan_4"}  # the failed sample has no grasp
    scores = pd.read_csv(reports / "scores.csv").set_index("variant")
    assert scores.loc["scan_4", "sphere_unseen_mm"] >= 0 and pd.isna(scores.loc["sigma_0", "sphere_unseen_mm"])
    page = (reports / "noise.md").read_text()
    rows = {(r.variant, r.cage): r.passed for r in grasps.itertuples()}
    cell = {True: "100 % (21–100), n 1", False: "0 % (0–79), n 1"}
    assert f"| S2 | net | {cell[rows['sigma_0', 'S2']]} | {cell[rows['scan_4', 'S2']]} | – |" in page
    assert "K = 1 noisy meshes per object; objects (scales): dumbbells (4); hands S2: net; S1: net." in page
    assert "scan, 1 view, dumbbells sample 1: ReconstructionError" in page
    for picture in ("noise_success.png", "noise_geometry.png", "noise_meshes.png"):
        assert (reports / picture).stat().st_size > 10_000


def test_the_report_is_rendered_from_its_tables_alone(sweep, tmp_path):
    _, reports = sweep
    for name in ("meshes.csv", "scores.csv", "grasps.csv", "sweep.json"):
        (tmp_path / name).write_bytes((reports / name).read_bytes())
    assert noise_report.render(noise_report.load(tmp_path)) == (reports / "noise.md").read_text()
    grasps = pd.read_csv(tmp_path / "grasps.csv")
    grasps.loc[grasps["variant"] == "sigma_0", "passed"] = ~grasps.loc[grasps["variant"] == "sigma_0", "passed"]
    grasps.to_csv(tmp_path / "grasps.csv", index=False)
    assert noise_report.render(noise_report.load(tmp_path)) != (reports / "noise.md").read_text()


def test_a_variant_must_be_a_valid_run_of_its_file(tmp_path):
    params = write_params(tmp_path, ["dumbbells"], extra={"variants": {"wide": ["noise.sigma=2"]}})
    with pytest.raises(ParamsError, match=r"(?s)variants\.wide.*noise\.sigma: Input should be less than or equal to 0\.5"):
        load_params(params)
    data = yaml.safe_load(params.read_text())
    data["variants"] = {"Bad Name": []}
    params.write_text(yaml.safe_dump(data))
    with pytest.raises(ParamsError, match="variant name 'Bad Name'"):
        load_params(params)


def test_the_readme_noise_table_is_the_reports():
    readme = (ROOT / "README.md").read_text()
    block = readme[readme.index("<!-- noise:"):readme.index("<!-- /noise -->")]
    table = block[block.index("| cage"):].strip()
    assert table == noise_report.headline_table(noise_report.load(ROOT / "reports" / "noise"))


def test_the_readme_quotes_the_noise_sweep_as_its_report_says():
    import json
    import re

    readme = (ROOT / "README.md").read_text()
    start = readme.index("**Noise as sensors make it.**")
    paragraph = readme[start:readme.index("\n\n", start)]
    report = (ROOT / "reports" / "noise" / "noise.md").read_text()
    figures = re.findall(r"\b\d+ of \d+\b|\b\d+/\d+ closed", paragraph)
    assert figures and all(f in report for f in figures), [f for f in figures if f not in report]
    sweep = json.loads((ROOT / "reports" / "noise" / "sweep.json").read_text())
    walls = {f"{v['wall_s'] / 60:.1f} min" for v in sweep["variants"].values()}
    total = f"{sum(v['wall_s'] for v in sweep['variants'].values()) / 60:.1f} min"
    quoted = [m for m in re.findall(r"\d+(?:\.\d+)? min", paragraph) if m != "90 min"]  # 90: the target
    assert quoted and all(m in walls | {total} for m in quoted), quoted


def test_the_paper_noise_is_paired_with_table1_verdicts():
    labels = {"object": ["cup"] * 3, "scale": [1, 1, 4], "sample": [1, 2, 1], "hand": ["net"] * 3, "cage": ["S2"] * 3}
    meshes = pd.DataFrame({"variant": ["sigma_1", "sigma_0"], "model": ["uniform"] * 2, "sigma": [0.01, 0.0]})
    grasps = pd.DataFrame({**labels, "variant": ["sigma_1"] * 3, "passed": [True, False, True]})
    table1 = pd.DataFrame({**labels, "passed": [True, True, True]})
    data = {"meshes": meshes, "grasps": grasps, "table1": table1}
    assert "1 of 3 of its verdicts differ" in noise_report.table1_agreement(data)
    data["table1"] = table1.assign(passed=[True, False, True])
    assert "its 3 verdicts are those of Table I" in noise_report.table1_agreement(data)
    data["table1"] = None
    assert noise_report.table1_agreement(data) == ""
    data["table1"] = table1
    data["meshes"] = meshes[meshes["variant"] == "sigma_0"]
    assert noise_report.table1_agreement(data) == ""
