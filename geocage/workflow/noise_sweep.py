"""The noise sweep's data: what each variant of ``params/noise_sweep.yaml`` made, read from the store.

A variant is the params file run with its ``variants.<name>`` overrides (benchmarks/noise_sweep.py
runs them, publishing each to ``REPORTS/<name>/``). For each variant this module reads the mesh
stages' artefacts from the store (found through the task graph) and the rest from the variant's
published ``results.csv``, so that the tables stay readable after a change of the code that
moves the keys of the scores and grasp tasks but not of the mesh stages:

* ``meshes`` (store): per object and sample, whether the reconstruction succeeded (a task the
  run could not compute is ``failed``; its reason comes from the run's log when the caller has
  it), the genus of the Poisson surface and of the remesh, and for a scan the points it holds;
* ``scores`` (results.csv, with the store's scan points): per object, sample and scale, S of the
  best S^2 ball and W of the best S^1 ball (in units of pi), and for a scan how far each chosen
  centre lies from the nearest scan point, in millimetres at the scan's physical size (the
  report counts those farther than its ``UNSEEN_MM`` as on surface that Poisson invented: under
  the table, behind the object);
* ``grasps`` (results.csv): per grasp, the verdict (replicate 1: Table I's) and the certificate's.

A variant whose failed reconstructions kept its aggregate from running (a scan Poisson could not
close) has no results.csv; its scores and grasps are read from the store instead.

The tables are written as CSV under ``reports/noise/`` and the report (geocage/reporting/
noise_report.py) is rendered from them alone. (This module reads the task graph, so it lives
in geocage.workflow; the report below it knows only the tables.)
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from geocage.workflow.cache import Store
from geocage.workflow.graph import build_graph
from geocage.workflow.params import load_params

MESH_COLUMNS = ["variant", "object", "sample", "model", "sigma", "views", "status", "reason",
                "poisson_genus", "genus", "points"]
SCORE_COLUMNS = ["variant", "object", "sample", "scale", "sphere_score_pi", "winding_pi",
                 "sphere_unseen_mm", "circle_unseen_mm"]
GRASP_COLUMNS = ["variant", "object", "sample", "scale", "hand", "cage", "passed", "cage_certified"]


def variant_tasks(params_path: Path, name: str):
    """(validated params, tasks) of variant ``name`` of the params file."""
    params, _ = load_params(params_path)
    if name not in params.variants:
        raise ValueError(f"{params_path}: no variant {name!r} (variants: {', '.join(params.variants)})")
    overrides = list(params.variants[name])
    varied, base = load_params(params_path, overrides)
    return varied, build_graph(varied, base)


def noise_label(params) -> str:
    """``uniform 1 %`` or ``scan, 4 views``: a variant's noise, as the report names it."""
    if params.noise.model == "scan":
        views = params.noise.scan.views
        return f"scan, {views} view{'s' if views != 1 else ''}"
    return f"uniform {100 * params.noise.sigma:g} %"


def _summary(store: Store, task) -> dict | None:
    if store.check(task.stage, task.key) is not None:
        return None
    return store.meta(task.stage, task.key).get("summary", {})


def mesh_rows(name: str, params, tasks, store: Store, reasons: dict[str, str]) -> list[dict]:
    """One row per object and sample (see the module docstring)."""
    rows = []
    model, sigma, views = params.noise.model, params.noise.sigma, params.noise.scan.views
    for task in tasks:
        if task.stage not in ("reconstruct", "scan_surface"):
            continue
        remesh = next(t for t in tasks if t.stage == "remesh" and t.inputs["mesh"].key == task.key)
        points = _summary(store, task.inputs["points"]) or {}
        recon, final = _summary(store, task), _summary(store, remesh)
        status = "ok" if final is not None else "failed" if recon is None else "remesh failed"
        rows.append({"variant": name, "object": task.label["object"], "sample": task.label["sample"],
                     "model": model, "sigma": sigma if model == "uniform" else np.nan,
                     "views": views if model == "scan" else np.nan, "status": status,
                     "reason": reasons.get(task.name if recon is None else remesh.name, "") if status != "ok" else "",
                     "poisson_genus": recon.get("poisson_genus", recon.get("genus")) if recon else np.nan,
                     "genus": final.get("genus") if final else np.nan, "points": points.get("points", np.nan)})
    return rows


def unseen_distances(store: Store, scan_task, remesh_task, vertices_of_interest) -> list[float]:
    """Millimetres from each given remesh vertex to the nearest scan point."""
    from scipy.spatial import cKDTree

    from geocage.mesh.io import read_ply, read_ply_normals

    points, _ = read_ply_normals(store.path("scan", scan_task.key) / "points.ply")
    vertices, _ = read_ply(store.path("remesh", remesh_task.key) / "mesh.ply")
    with np.load(store.path("scan", scan_task.key) / "scan.npz") as arrays:
        metres_per_unit = float(arrays["metres_per_unit"])
    distance, _ = cKDTree(points).query(vertices[np.asarray(vertices_of_interest, dtype=np.int64)])
    return [float(d * metres_per_unit * 1000.0) for d in distance]


def published_results(reports: Path, name: str) -> pd.DataFrame | None:
    """The variant's ``REPORTS/<name>/results.csv`` (rank-1 rows), or None if it has none."""
    path = reports / name / "results.csv"
    if not path.is_file():
        return None
    table = pd.read_csv(path, keep_default_na=False, na_values=[""])
    return table[table["rank"].isna() | (table["rank"] == 1)]


def score_rows(name: str, tasks, store: Store, results: pd.DataFrame) -> list[dict]:
    """One row per object, sample and scale of the variant's results (see the module docstring)."""
    rows = []
    remeshes = {(t.label["object"], t.label["sample"]): t for t in tasks if t.stage == "remesh"}
    for (obj, sample, scale), group in results.groupby(["object", "sample", "scale"], sort=False):
        first = group.iloc[0]
        row = {"variant": name, "object": obj, "sample": int(sample), "scale": float(scale),
               "sphere_score_pi": float(first["sphere_score_pi"]), "winding_pi": float(first["winding_pi"]),
               "sphere_unseen_mm": np.nan, "circle_unseen_mm": np.nan}
        remesh = remeshes[(obj, int(sample))]
        points = remesh.inputs["mesh"].inputs["points"]
        if points.stage == "scan":
            row["sphere_unseen_mm"], row["circle_unseen_mm"] = unseen_distances(
                store, points, remesh, [int(first["sphere_vertex"]), int(first["circle_vertex"])])
        rows.append(row)
    return rows


def grasp_rows(name: str, results: pd.DataFrame) -> list[dict]:
    """One row per grasp of the variant's results with its certificate, if computed."""
    grasps = results[results["hand"].notna() & (results["hand"] != "")]
    certificate = grasps["certificate"] if "certificate" in grasps else pd.Series(np.nan, index=grasps.index)
    return [{"variant": name, "object": r.object, "sample": int(r.sample), "scale": float(r.scale), "hand": r.hand,
             "cage": r.cage, "passed": bool(r.passed), "cage_certified": None if pd.isna(c) else c == "no_escape_found"}
            for r, c in zip(grasps.itertuples(), certificate)]


def score_rows_from_store(name: str, tasks, store: Store) -> list[dict]:
    """score_rows for a variant with no published results.csv (a run whose aggregate could not run
    because reconstructions failed): one row per scores task it computed, from the store."""
    rows = []
    for task in tasks:
        if task.stage != "scores" or "ranking" in task.context.get("tags", {}) and task.context["tags"]["rank"] != 1:
            continue
        summary = _summary(store, task)
        if summary is None:
            continue
        row = {"variant": name, **{k: task.label[k] for k in ("object", "sample", "scale")},
               "sphere_score_pi": summary["best_sphere_score_pi"], "winding_pi": summary["best_winding_pi"],
               "sphere_unseen_mm": np.nan, "circle_unseen_mm": np.nan}
        remesh = task.inputs["mesh"]
        points = remesh.inputs["mesh"].inputs["points"]
        if points.stage == "scan":
            row["sphere_unseen_mm"], row["circle_unseen_mm"] = unseen_distances(
                store, points, remesh, [summary["best_sphere_vertex"], summary["best_circle_vertex"]])
        rows.append(row)
    return rows


def grasp_rows_from_store(name: str, tasks, store: Store) -> list[dict]:
    """grasp_rows for a variant with no published results.csv, from the store: one row per grasp
    it verified (replicate 1) with its certificate, if computed."""
    certified = {}
    for task in tasks:
        if task.stage == "certify":
            summary = _summary(store, task)
            if summary is not None:
                certified[task.inputs["grasp"].key] = summary.get("outcome") == "no_escape_found"
    rows = []
    for task in tasks:
        if task.stage != "verify" or task.label.get("replicate", 1) != 1 or store.check(task.stage, task.key):
            continue
        result = json.loads((store.path(task.stage, task.key) / "result.json").read_text())
        rows.append({"variant": name, **{k: task.label[k] for k in ("object", "sample", "scale", "hand", "cage")},
                     "passed": bool(result["passed"]), "cage_certified": certified.get(task.inputs["grasp"].key)})
    return rows


def collect(params_path: Path, store: Store, reports: Path, names: list[str] | None = None,
            reasons: dict[str, dict[str, str]] | None = None) -> dict[str, pd.DataFrame]:
    """The three tables over the variants ``names`` (all of the file's by default), each
    variant's run published to ``reports/<name>/``; ``reasons``: variant -> task name -> why it
    failed (from the run's log)."""
    params, _ = load_params(params_path)
    meshes, scores, grasps = [], [], []
    for name in names or list(params.variants):
        varied, tasks = variant_tasks(params_path, name)
        results = published_results(reports, name)
        meshes += mesh_rows(name, varied, tasks, store, (reasons or {}).get(name, {}))
        if results is None:  # failed reconstructions blocked the aggregate: the rest from the store
            scores += score_rows_from_store(name, tasks, store)
            grasps += grasp_rows_from_store(name, tasks, store)
        else:
            scores += score_rows(name, tasks, store, results)
            grasps += grasp_rows(name, results)
    return {"meshes": pd.DataFrame(meshes, columns=MESH_COLUMNS), "scores": pd.DataFrame(scores, columns=SCORE_COLUMNS),
            "grasps": pd.DataFrame(grasps, columns=GRASP_COLUMNS)}


def example_meshes(params_path: Path, store: Store, names: list[str], obj: str, sample: int = 1) -> list:
    """[(title, vertices, faces)]: the original of ``obj`` and each variant's remesh of ``sample``
    (a variant whose reconstruction failed shows no mesh: (title, None, None))."""
    from geocage.mesh.io import read_ply

    shown = []
    for index, name in enumerate(names):
        varied, tasks = variant_tasks(params_path, name)
        if index == 0:
            load = next(t for t in tasks if t.stage == "load" and t.label["object"] == obj)
            if store.check("load", load.key) is None:
                shown.append(("original", *read_ply(store.path("load", load.key) / "mesh.ply")))
        remesh = next(t for t in tasks if t.stage == "remesh" and t.label["object"] == obj and t.label["sample"] == sample)
        title = noise_label(varied)
        if store.check("remesh", remesh.key) is None:
            genus = store.meta("remesh", remesh.key).get("summary", {}).get("genus")
            shown.append((f"{title} (genus {genus:g})", *read_ply(store.path("remesh", remesh.key) / "mesh.ply")))
        else:
            shown.append((f"{title}: no closed reconstruction", None, None))
    return shown
