"""aggregate: every score, verify result and certificate in one tidy table, and the paper's
Table I from it.

A thin runner: it reads the ``meta.json``, ``result.json`` and ``certificate.json`` of its
input tasks; the tables and plots are made by :mod:`geocage.reporting.tables` and
:mod:`geocage.reporting.certificates`. Outputs (copied by geocage.workflow.publish to
``reports/`` after a complete run, to ``reports/partial/`` after any other):

* ``results.csv``: one row per object, scale, sample, hand and cage type, with the best
  sphere score and winding angle of that sample and scale (multiples of pi; beside them the
  largest paper-literal winding angle, ``winding_paper_pi``), whether the grasp passed,
  the verifier's distances, and where to look: ``verify_key`` (the artefact folder
  ``data/derived/verify/<key>/``) and ``entity`` (the task's entity path in
  ``reports/recordings/<object>.rrd``). Rows without a hand (only scores) have empty
  hand columns. Deterministic: no wall times (those go to ``timings.csv``, one row per
  input task).
* ``table1.csv`` / ``table1.tex`` / ``table1.txt``: the paper's layout: per object and
  scale the best curvature integral and winding value (mean and sample std, ddof = 1,
  over the K samples, in multiples of pi) and the success rate of every hand, with n and
  a 95 % Wilson interval in the CSV; the LaTeX is a complete ``table*``. ``table1.png``:
  that LaTeX compiled (without TeX a warning, never a failed task).
* ``table1_vs_paper.md``: Table I cell by cell against the paper's (data/paper/table1.csv).
* with ``verify.replicates`` R > 1: ``results.csv`` gains ``shakes`` and ``shake_passes``
  (its ``passed`` stays replicate 1's, Table I's verdict), ``replicates.csv`` has one row
  per shake and ``replicates.md`` the agreement (geocage.reporting.replicates).
* ``certificate.md`` / ``certificate.png``: shake test against caging certificate per hand
  and cage (geocage.reporting.certificates); ``results.csv`` has the certificate's columns.
* ``success_by_scale.png`` and ``paper_comparison.png`` (a plot that cannot be drawn is
  a warning, never a failed task).
"""

from __future__ import annotations

import json

import pandas as pd

from geocage.reporting import recording
from geocage.reporting.certificates import add_certificates, agreement_table, certificate_markdown, plot_certificates
from geocage.reporting.centres import task_entity
from geocage.reporting.entities import entity_path
from geocage.reporting.replicates import add_replicate_counts, replicates_markdown, shake_table
from geocage.reporting.tables import (LatexUnavailable, comparison_markdown, plot_paper_comparison,
                                      plot_success_by_scale, render_latex_table, results_table, table1, table1_latex,
                                      table1_text)


def table1_rows(results: pd.DataFrame, ranking: str) -> pd.DataFrame:
    """The rows Table I is made of: the best centre (rank 1) of ``ranking`` (scores.ranking), every
    row of a run that grasps nothing else."""
    chosen = results["hand"].astype(str).eq("") | ((results["ranking"] == ranking) & (results["rank"] == 1))
    return results[chosen]


def run(ctx) -> dict:
    scores, verifies, shakes, certificates, timings = [], [], [], [], []
    tags = ctx.context.get("centres", {})  # task name -> ranking and rank (synthesize.rankings / candidates)
    for name, folder in sorted(ctx.inputs.items()):
        meta = json.loads((folder / "meta.json").read_text())
        centre = {"ranking": ctx.params["ranking"], "rank": 1, **tags.get(name, {})}
        timings.append({**{k: meta["label"].get(k) for k in ("object", "scale", "sample", "hand", "cage")},
                        **({"replicate": meta["label"]["replicate"]} if "replicate" in meta["label"] else {}),
                        "stage": meta["stage"], "wall_time_s": round(meta["wall_time"], 4)})
        if meta["stage"] == "scores":
            if centre["ranking"] == ctx.params["ranking"]:  # another scored ranking's best: its grasps' rows only
                scores.append({**meta["label"], **meta["summary"], "ranking": centre["ranking"],
                               "entity": entity_path("scores", meta["label"])})
        elif meta["stage"] == "verify":
            shake = {**json.loads((folder / "result.json").read_text()), **centre, "verify_key": folder.name,
                     "entity": task_entity("verify", meta["label"]), "replicate": meta["label"].get("replicate", 1)}
            shakes.append(shake)
            if shake["replicate"] == 1:  # Table I's verdict; the others are verify.replicates > 1
                verifies.append(shake)
        elif meta["stage"] == "certify":
            certificate = json.loads((folder / "certificate.json").read_text())
            certificate.pop("path", None)  # the poses stay in the artefact
            certificates.append({**certificate, **centre, "certify_key": folder.name})
    results = add_certificates(results_table(scores, verifies), certificates)
    replicated = len(shakes) > len(verifies)
    if replicated:  # verify.replicates > 1: every shake, and the passes per grasp
        shake_rows = shake_table(shakes)
        results = add_replicate_counts(results, shake_rows)
        shake_rows.to_csv(ctx.out / "replicates.csv", index=False, float_format="%.6g")
        (ctx.out / "replicates.md").write_text(replicates_markdown(shake_rows))
    objects = ctx.params["objects"]
    table = table1(table1_rows(results, ctx.params["ranking"]), objects)
    results.to_csv(ctx.out / "results.csv", index=False, float_format="%.6g")
    timing_columns = ["object", "scale", "sample", "hand", "cage"] + (["replicate"] if replicated else [])
    pd.DataFrame(timings, columns=timing_columns + ["stage", "wall_time_s"]).to_csv(ctx.out / "timings.csv", index=False)
    table.to_csv(ctx.out / "table1.csv", index=False, float_format="%.6g")
    (ctx.out / "table1.tex").write_text(table1_latex(table, ctx.params["decimals"], samples=ctx.params.get("samples"),
                                                     sigma=ctx.params.get("sigma")))
    try:  # the table as a reader of the paper sees it; without TeX a warning, the .tex is the result
        render_latex_table((ctx.out / "table1.tex").read_text(), ctx.out / "table1.png")
    except (LatexUnavailable, RuntimeError, OSError) as exc:
        ctx.warn(f"table1.png was not rendered: {exc}")
    text = table1_text(table)
    (ctx.out / "table1.txt").write_text(text + "\n")
    paper = pd.read_csv(ctx.context["paper_table"])
    (ctx.out / "table1_vs_paper.md").write_text(comparison_markdown(table, paper))
    recording.log_text(ctx.rec, "aggregate/table1", "```\n" + text + "\n```")
    agreement = agreement_table(results) if certificates else None
    if agreement is not None:
        (ctx.out / "certificate.md").write_text(certificate_markdown(agreement, ctx.params.get("certify_budget")))
    plots = {"success_by_scale.png": lambda path: plot_success_by_scale(table, path, paper),
             "paper_comparison.png": lambda path: plot_paper_comparison(table, paper, path)}
    if agreement is not None:
        plots["certificate.png"] = lambda path: plot_certificates(agreement, path)
    for image, plot in plots.items():
        try:  # a plot that cannot be drawn is a warning: the tables above are the results
            plot(ctx.out / image)
        except Exception as exc:  # noqa: BLE001 - matplotlib backends fail in many ways
            (ctx.out / image).unlink(missing_ok=True)
            ctx.warn(f"{image} was not drawn: {type(exc).__name__}: {exc}")
            continue
        ctx.rec.log(f"aggregate/{image[:-4]}", recording.rr.EncodedImage(path=ctx.out / image))
    return {"rows": int(len(results)), "cells": int(len(table)), "verify_results": len(shakes),
            "certificates": len(certificates)}
