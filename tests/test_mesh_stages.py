"""noise -> reconstruct -> remesh on the paper's four objects, with the default (paper) parameters."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import run_pipeline, write_params

from geocage.mesh.io import edge_length_stats, read_ply, topology

OBJECTS = ["dumbbells", "pony", "cup", "bunny"]


def _remesh_results(store: Path) -> dict[str, dict]:
    results = {}
    for folder in (store / "remesh").glob("[0-9a-f]*"):
        meta = json.loads((folder / "meta.json").read_text())
        vertices, faces = read_ply(folder / "mesh.ply")
        results[meta["label"]["object"]] = {"meta": meta, "vertices": vertices, "faces": faces}
    return results


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("noisy")
    params = write_params(tmp, OBJECTS, fast=False)
    assert run_pipeline(params, tmp / "derived", "--until", "remesh") == 0
    return _remesh_results(tmp / "derived")


@pytest.fixture(scope="module")
def noiseless(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("noiseless")
    params = write_params(tmp, ["cup", "bunny"], fast=False, extra={"noise": {"sigma": 0.0}})
    assert run_pipeline(params, tmp / "derived", "--until", "remesh") == 0
    return _remesh_results(tmp / "derived")


@pytest.mark.parametrize("name", OBJECTS)
def test_remeshed_objects_are_closed_manifold_with_1000_vertices(noisy, name):
    result = noisy[name]
    topo = topology(result["vertices"], result["faces"])
    assert topo.closed_manifold and topo.components == 1
    assert abs(len(result["vertices"]) - 1000) <= 50
    # remeshing keeps the genus of its input (the reconstruction)
    assert result["meta"]["summary"]["euler"] == result["meta"]["summary"]["input_euler"]


@pytest.mark.parametrize("name", ["dumbbells", "cup", "bunny"])
def test_remeshed_edges_within_30_percent_of_mean(noisy, name):
    stats = edge_length_stats(noisy[name]["vertices"], noisy[name]["faces"])
    assert stats["edges_within_30pct"] >= 0.99, stats


def test_noiseless_cup_has_genus_1_and_bunny_genus_0(noiseless):
    assert topology(noiseless["cup"]["vertices"], noiseless["cup"]["faces"]).genus == 1
    assert topology(noiseless["bunny"]["vertices"], noiseless["bunny"]["faces"]).genus == 0


def test_genus_of_every_sample_is_recorded(noisy):
    for result in noisy.values():
        assert result["meta"]["summary"]["genus"] is not None


def test_estimated_normals_give_a_closed_surface_of_the_right_genus(tmp_path):
    """normals: estimate (open3d estimation and orientation) on a thick, genus-0 object."""
    params = write_params(tmp_path, ["bunny"], extra={"reconstruct": {"normals": "estimate"}})
    assert run_pipeline(params, tmp_path / "derived", "--until", "reconstruct") == 0
    [meta_path] = list((tmp_path / "derived" / "reconstruct").glob("*/meta.json"))
    summary = json.loads(meta_path.read_text())["summary"]
    assert summary["normals"] == "estimate" and summary["closed_manifold"] and summary["genus"] == 0
    assert summary["normal_vote"] > 0.8  # the extreme points' normals point outwards


@pytest.mark.parametrize("name", ["bunny", "dumbbells"])
def test_table1_best_sphere_score_at_scale_1_is_4pi(noisy, name):
    from geocage.scores.scoring import best_centres, score_mesh

    result = score_mesh(noisy[name]["vertices"], noisy[name]["faces"], radius=np.pi / 1)
    p_sphere, _ = best_centres(result)
    assert abs(result.sphere_score[p_sphere] / np.pi - 4.0) <= 0.01


def test_noiseless_cup_total_curvature_is_zero(noiseless):
    from geocage.scores.scoring import score_mesh

    result = score_mesh(noiseless["cup"]["vertices"], noiseless["cup"]["faces"], radius=np.pi)
    assert abs(result.gauss_curvature.sum()) < 1e-9


def _score_fields(result) -> dict:
    """Every array a ScoreResult holds, with its winding paths and both rankings' first ten."""
    fields = {name: value for name, value in vars(result).items() if isinstance(value, np.ndarray)}
    paths = result._paths
    fields.update({f"paths.{name}": getattr(paths, name) for name in paths.__dataclass_fields__})
    fields["best_sphere"], fields["best_circle"] = result.best_sphere(10), result.best_circle(10)
    return fields


@pytest.mark.parametrize("ranking", ["holdable", "paper"])
@pytest.mark.parametrize("name", OBJECTS)
def test_compiled_winding_paths_equal_the_numpy_reference_on_table1_remeshes(noisy, name, ranking, monkeypatch):
    """The compiled loops (the walk in geocage/scores/winding_kernels.py, the hop balls'
    growth, the homology and the ring parities) and the whole balls' moments and axes found
    once per component give every score, path and chosen centre of the numpy references
    (moments and axes per centre) bit for bit, at every Table I scale of the object."""
    import functools

    from geocage.scores import ranking as rankings
    from geocage.scores import scoring, winding
    from geocage.scores.geodesic import ball_moments, hop_balls, principal_axes
    from geocage.workflow.params import load_params

    params, _ = load_params(Path(__file__).resolve().parent.parent / "params.yaml")
    vertices, faces = noisy[name]["vertices"], noisy[name]["faces"]
    for scale in params.experiment.scales[name]:
        compiled = _score_fields(scoring.score_mesh(vertices, faces, np.pi / scale, ranking=ranking))
        with monkeypatch.context() as patch:
            patch.setattr(scoring, "winding_paths", functools.partial(winding.winding_paths, compiled=False))
            patch.setattr(scoring, "hop_balls", functools.partial(hop_balls, compiled=False))
            patch.setattr(rankings.CutParity, "_homology", property(lambda self: self.homology(compiled=False)))
            patch.setattr(rankings.CutParity, "non_separating",
                          functools.partialmethod(rankings.CutParity.non_separating, compiled=False))
            patch.setattr(scoring, "ball_moments", lambda balls, v, k, labels=None: ball_moments(balls, v, k))
            patch.setattr(scoring, "principal_axes", lambda covariances, labels=None: principal_axes(covariances))
            reference = _score_fields(scoring.score_mesh(vertices, faces, np.pi / scale, ranking=ranking))
        assert compiled.keys() == reference.keys()
        for field, value in reference.items():
            value, other = np.asarray(value), np.asarray(compiled[field])
            assert value.dtype == other.dtype and value.shape == other.shape, (scale, field)
            assert value.tobytes() == other.tobytes(), (scale, field)
        assert len(compiled["paths.vertex"]) > len(vertices)  # paths were walked
