"""The paper's Figs. 7 and 8 from the committed default run: ``reports/figures/fig7.png``, ``fig8.png``.

    python benchmarks/paper_figures.py [--params params.yaml] [--store data/derived] [--reports reports]
        [--scale 4] [--figures 7 8]

As the paper's Fig. 7: the original and a noisy reconstructed mesh side by side with the five
highest-scoring areas, S^2 (sphere score S) on the pony and S^1 (winding W) on the cup, faces
coloured by the score. The noisy mesh is sample 1's remesh from the store (its scores.npz gives
the ranking the run used); the original's scores are computed here with the run's scores
settings (geocage.scores.scoring.score_mesh), since the pipeline scores only noisy meshes.
The original is scored as it is, not remeshed: the cup's long, thin faces make its balls
(hops along edges) narrow strips there, where the isotropic remesh gives round ones.

Fig. 8, as the paper's: rows of attempted cages on its objects and sizes (S2: the cup at scale 1,
the dumbbells at 4, the pony at 8; S1: the cup at 8, the pony at 4), sample 1; first the noisy
mesh with the ball at the chosen centre (results.csv's, the run's ranking) red and for S1 its
winding path blue, then each of the cage's hands as synthesize placed and closed it, a
screenshot of the merged recording's placement tab in Rerun's own viewer (geocage/reporting/
blueprint.py), titled with the shake test's verdict.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from geocage.mesh.io import read_ply  # noqa: E402
from geocage.reporting.figures import fig7, fig8  # noqa: E402
from geocage.scores.scoring import score_mesh  # noqa: E402
from geocage.workflow.cache import Store  # noqa: E402
from geocage.workflow.graph import build_graph  # noqa: E402
from geocage.workflow.params import load_params  # noqa: E402

SHOWN = (("pony", "S2"), ("cup", "S1"))
FIG8_ROWS = (("cup", 1, "S2"), ("dumbbells", 4, "S2"), ("pony", 8, "S2"), ("cup", 8, "S1"), ("pony", 4, "S1"))


def scored(vertices, faces, settings: dict, scale: float, cage: str, top: int = 5):
    """(per-vertex score, the balls of the ``top`` best centres) of one mesh."""
    result = score_mesh(vertices, faces, float(np.pi / scale), **settings)
    best = result.best_sphere(top) if cage == "S2" else result.best_circle(top)
    values = result.sphere_score if cage == "S2" else result.winding
    return values, [result.ball(int(p)) for p in best]


def stored_mesh(store: Store, task):
    """The mesh.ply of ``task`` in the store, or an exit naming the missing file and the command."""
    path = store.path(task.stage, task.key) / "mesh.ply"
    if not path.is_file():
        raise SystemExit(f"{path} is missing ({task.name} is not in the store {store.root}); run "
                         f"python pipeline.py --until {task.stage} --store {store.root}, or pass --store")
    return read_ply(path)


def placement_picture(rrd: Path, tasks, store: Store, obj: str, entities: list[str], grasp: str, up: str, png: Path):
    """The placement tab of object ``obj``'s ``grasp`` in Rerun's viewer, cropped to its 3-D view;
    (h, w, 3) uint8."""
    from PIL import Image

    from geocage.reporting import blueprint, recording
    from geocage.workflow.view import grasp_record

    layout = blueprint.object_blueprint(entities, grasp=grasp, up=up, tab="placement", play="end", panels=False,
                                        grasp_record=grasp_record(tasks, store, grasp, obj))
    image = np.asarray(Image.open(blueprint.screenshot(rrd, png, layout, recording.APPLICATION_ID, size=(560, 480),
                                                       only=blueprint.shown_prefixes(1, grasp))))
    height, width = image.shape[:2]
    return image[int(0.12 * height):int(0.92 * height), int(0.08 * width):int(0.92 * width), :3]


def fig8_rows(params, tasks, store: Store, reports: Path, scratch: Path) -> list[dict]:
    """The rows of Fig. 8 (see the module docstring) from the run published to ``reports``."""
    import pandas as pd

    from geocage.reporting.centres import task_entity

    results = pd.read_csv(reports / "results.csv", keep_default_na=False, na_values=[""])
    settings = params.scores.model_dump(exclude={"top"})
    rows = []
    for obj, scale, cage in FIG8_ROWS:
        remesh = next(t for t in tasks if t.stage == "remesh" and t.label["object"] == obj and t.label["sample"] == 1)
        vertices, faces = stored_mesh(store, remesh)
        mine = results[(results["object"] == obj) & (results["scale"] == scale) & (results["sample"] == 1)
                       & (results["cage"] == cage) & (results["rank"].isna() | (results["rank"] == 1))]
        centre = int(mine["sphere_vertex" if cage == "S2" else "circle_vertex"].iloc[0])
        result = score_mesh(vertices, faces, float(np.pi / scale), **settings)
        entities = [task_entity(t.stage, t.label) for t in tasks if t.label.get("object") == obj]
        up, cells = params.objects[obj].up, []
        for hand in getattr(params.hands, cage):
            row = mine[mine["hand"] == hand]
            grasp = f"verify/k01/s{scale:g}/{hand}/{cage}"
            picture = placement_picture(reports / "recordings" / f"{obj}.rrd", tasks, store, obj, entities, grasp, up,
                                        scratch / f"{obj}_{scale:g}_{hand}_{cage}.png")
            cells.append((hand, picture, bool(row["passed"].iloc[0]) if len(row) else None))
            print(f"  {obj} scale {scale:g} {cage} {hand}: {'passed' if cells[-1][2] else 'failed'}", flush=True)
        name, value = ("S", result.sphere_score[centre]) if cage == "S2" else ("W", result.winding[centre])
        rows.append({"vertices": vertices, "faces": faces, "values": result.sphere_score if cage == "S2" else
                     result.winding, "ball": result.ball(centre), "up": up, "cells": cells,
                     "path": result.path(centre) if cage == "S1" else None,
                     "title": f"{obj}, scale {scale:g}, {cage}\n{name} = {value / np.pi:.2f} pi at vertex {centre}"})
    return rows


def main() -> None:
    import tempfile

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--params", default=str(ROOT / "params.yaml"))
    parser.add_argument("--store", default=str(ROOT / "data" / "derived"))
    parser.add_argument("--reports", default=str(ROOT / "reports"))
    parser.add_argument("--scale", type=float, default=4.0)
    parser.add_argument("--figures", nargs="+", default=["7", "8"], choices=["7", "8"])
    parser.add_argument("--out", default=str(ROOT / "reports" / "figures"))
    args = parser.parse_args()
    params, base = load_params(args.params)
    store, tasks = Store(Path(args.store)), build_graph(params, base)
    out = Path(args.out)
    if "8" in args.figures:
        with tempfile.TemporaryDirectory() as scratch:
            fig8(fig8_rows(params, tasks, store, Path(args.reports), Path(scratch)), out / "fig8.png")
        print("wrote", out / "fig8.png")
    if "7" not in args.figures:
        return
    settings = params.scores.model_dump(exclude={"top"})
    panels = []
    for obj, cage in SHOWN:
        load = next(t for t in tasks if t.stage == "load" and t.label["object"] == obj)
        remesh = next(t for t in tasks if t.stage == "remesh" and t.label["object"] == obj and t.label["sample"] == 1)
        for task, kind in ((load, "original"), (remesh, "noisy, sample 1")):
            if store.check(task.stage, task.key) is not None:
                raise SystemExit(f"{task.name} is not in {args.store}: run the pipeline first")
            vertices, faces = stored_mesh(store, task)
            values, balls = scored(vertices, faces, settings, args.scale, cage)
            name = "S" if cage == "S2" else "W"
            panels.append({"vertices": vertices, "faces": faces, "values": values, "balls": balls,
                           "up": params.objects[obj].up,
                           "title": f"{obj}, {kind}\n{name} ({cage}), scale {args.scale:g}, {len(vertices):,} vertices"})
    fig7(panels, out / "fig7.png")
    print("wrote", out / "fig7.png")


if __name__ == "__main__":
    main()
