"""Screenshots of the merged recordings in Rerun's own viewer: what a user who opens them sees.

    python benchmarks/viewer_screenshots.py [OBJECT ...] [--params params.yaml] [--store data/derived]
        [--reports reports] [--out reports/figures/viewer] [--size 1500x950]

For each object (default: bunny and cup) of the run published to ``--reports``: the layout's
three tabs (geocage/reporting/blueprint.py) as the viewer draws them under xvfb-run,
each chosen by the blueprint sent beside the recording (the recording is not edited; the
viewer opens a copy of just the entities the tabs show, since it takes its picture before a
100 MB file has streamed in):

* ``<object>_mesh_stages.png``: load, noise, reconstruct, remesh and scores of sample 1;
* ``<object>_placement_<passed|failed>.png``: the hand after autoclose (end of ``synth_step``);
* ``<object>_grasp_<passed|failed>_<start|end>.png``: the shake test at step 0 and its last step,

for the first passing and the first failing articulated-hand grasp of Table I in results.csv
at the object's middle scale (then the nearest, by sample and hand). ``<out>/README.md`` lists every picture with what it shows.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import pandas as pd  # noqa: E402

from geocage.reporting import blueprint, recording  # noqa: E402
from geocage.reporting.centres import task_entity  # noqa: E402
from geocage.workflow.graph import build_graph  # noqa: E402
from geocage.workflow.params import load_params  # noqa: E402
from geocage.workflow.view import grasp_record  # noqa: E402


def chosen_grasps(results: pd.DataFrame, obj: str) -> dict[str, pd.Series]:
    """{"passed": row, "failed": row}: the first articulated-hand grasp of ``obj`` with that
    verdict in Table I's rows of results.csv (rank 1), at the middle of its scales if it has one
    there (the nearest scale else), by sample and hand."""
    rows = results[(results["object"] == obj) & results["hand"].notna() & (results["hand"] != "net")]
    if "rank" in rows:
        rows = rows[rows["rank"].isna() | (rows["rank"] == 1)]
    middle = sorted(rows["scale"].unique())[len(rows["scale"].unique()) // 2]  # at scale 1 the hand hides the object
    rows = rows.assign(away=(rows["scale"] - middle).abs()).sort_values(["away", "scale", "sample", "hand", "cage"],
                                                                        kind="stable")
    return {verdict: group.iloc[0] for verdict, group in
            (("passed", rows[rows["passed"]]), ("failed", rows[~rows["passed"]])) if len(group)}


def shots_of(obj: str, tasks, params, store: Path, results: pd.DataFrame) -> list[tuple[str, str, dict]]:
    """[(file name, what it shows, object_blueprint keywords)] for one object."""
    entities = [task_entity(t.stage, t.label) for t in tasks if t.label.get("object") == obj]
    up = params.objects[obj].up
    shots = [(f"{obj}_mesh_stages.png", f"{obj}, sample 1: load, noise, reconstruct, remesh and the S scores "
              "with the best balls, and the colour legend", {"entities": entities, "up": up, "tab": "mesh stages"})]
    for verdict, row in chosen_grasps(results, obj).items():
        grasp = row["entity"]
        label = f"{row['hand']} {row['cage']} at scale {row['scale']:g}, sample {int(row['sample'])} ({verdict})"
        common = {"entities": entities, "up": up, "grasp": grasp, "sample": int(row["sample"]),
                  "grasp_record": grasp_record(tasks, store, grasp, obj)}
        shots += [(f"{obj}_placement_{verdict}.png", f"placement of the {label}: the hand closed by autoclose on "
                   "the original, the chosen ball's vertices red", {**common, "tab": "placement", "play": "end"}),
                  (f"{obj}_grasp_{verdict}_start.png", f"shake test of the {label}, step 0, over its plots",
                   {**common, "tab": "grasp", "play": "start"}),
                  (f"{obj}_grasp_{verdict}_end.png", f"shake test of the {label}, its last step, and its verdict",
                   {**common, "tab": "grasp", "play": "end"})]
    return shots


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("objects", nargs="*", default=["bunny", "cup"])
    parser.add_argument("--params", default=str(ROOT / "params.yaml"))
    parser.add_argument("--store", default=str(ROOT / "data" / "derived"))
    parser.add_argument("--reports", default=str(ROOT / "reports"))
    parser.add_argument("--out", default=str(ROOT / "reports" / "figures" / "viewer"))
    parser.add_argument("--size", default="1500x950", help="window size in points (the PNG has twice the pixels)")
    args = parser.parse_args(argv)
    params, base = load_params(Path(args.params))
    tasks = build_graph(params, base)
    results = pd.read_csv(Path(args.reports) / "results.csv", keep_default_na=False, na_values=[""])
    out, size = Path(args.out), tuple(int(v) for v in args.size.split("x"))
    lines = ["# What the viewer shows", "",
             "Screenshots of the merged recordings in `reports/recordings/` taken by Rerun's own viewer "
             "(`python benchmarks/viewer_screenshots.py`; the tab and the time are set by the blueprint sent "
             "beside each recording).", ""]
    for obj in args.objects:
        rrd = Path(args.reports) / "recordings" / f"{obj}.rrd"
        if not rrd.is_file():
            parser.error(f"{rrd} does not exist: run the pipeline with recordings first")
        for name, caption, keywords in shots_of(obj, tasks, params, Path(args.store), results):
            start = time.perf_counter()
            layout = blueprint.object_blueprint(keywords.pop("entities"), panels=False, **keywords)
            only = blueprint.shown_prefixes(keywords.get("sample", 1), keywords.get("grasp"))
            blueprint.screenshot(rrd, out / name, layout, recording.APPLICATION_ID, size=size, only=only)
            print(f"{name}: {caption} ({time.perf_counter() - start:.0f} s)", flush=True)
            lines.append(f"- `{name}`: {caption}.")
    (out / "README.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {out / 'README.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
