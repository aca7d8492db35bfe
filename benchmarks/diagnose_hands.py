"""Replay the hand tasks of the Table I run with other hand options, in process, from the cache.

    python benchmarks/diagnose_hands.py --hand schunk_sdh --cage S2 [--rows dumbbells:4,cup:1]
        [--samples 1-10] [--set approach=palm] [--hands-folder DIR] [--friction 0] [--jobs 2]
        [--csv out.csv] [--render DIR]

For every selected (object, scale, sample) it reads the cached inputs of the ``synthesize``
task (scores, remesh, original, convex parts: run ``python pipeline.py --until scores`` and
``--until decompose`` first), synthesizes the hand's grasp as the stage does but with the
options of ``synthesize.hand`` overridden by ``--set KEY=VALUE`` and the hand files read from
``--hands-folder`` (a copy of ``data/hands/`` to try other preshapes or torques), then runs
the caging test with the task's own seed (``--friction`` and ``--set-verify KEY=VALUE``
override ``verify``). Nothing is written to the store. Prints, per row, the passes and why the
failures failed (fell / out of reach / too far), the palm's distance after the approach and how
many fingers touch the object; ``--csv`` keeps one line per task.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import math
import sys
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from geocage.workflow.cache import Store  # noqa: E402
from geocage.workflow.graph import build_graph  # noqa: E402
from geocage.workflow.params import load_params  # noqa: E402


def parse_samples(text: str) -> set[int]:
    out: set[int] = set()
    for piece in text.split(","):
        low, _, high = piece.partition("-")
        out.update(range(int(low), int(high or low) + 1))
    return out


def parse_sets(items) -> dict:
    out = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--set {item!r}: expected KEY=VALUE")
        out[key] = yaml.safe_load(value)
    return out


def replay(job: dict) -> dict:
    from geocage.grasp.closed import articulated_hand_builder
    from geocage.grasp.synthesis import synthesize_hand_grasp
    from geocage.hands.library import load_hand
    from geocage.mesh.io import read_ply
    from geocage.mesh.parts import load_parts
    from geocage.mesh.surface import closest_surface_points
    from geocage.sim.shake import verify_grasp

    inputs, label, cage = job["inputs"], job["label"], job["label"]["cage"]
    noisy_v, _ = read_ply(Path(inputs["mesh"]) / "mesh.ply")
    original_v, original_f = read_ply(Path(inputs["original"]) / "mesh.ply")
    parts = load_parts(Path(inputs["parts"]) / "parts.npz")
    with np.load(Path(inputs["scores"]) / "scores.npz", allow_pickle=False) as data:
        ranking = data["sphere_ranking" if cage == "S2" else "circle_ranking"]
        axis = data["sphere_axis" if cage == "S2" else "circle_axis"]
        line_centre = data["sphere_centre" if cage == "S2" else "circle_ring_centre"]
    points, normals, _ = closest_surface_points(original_v, original_f, noisy_v[[int(ranking[0])]])
    synth = job["synthesize"]
    mpu = label["scale"] * synth["finger_length"] / math.pi
    options = dict(synth["hand"])
    options["approach_mode"], options["autoclose_mode"] = options.pop("approach"), options.pop("autoclose")
    spec = load_hand(label["hand"], folder=job["hands_folder"])
    grasp = synthesize_hand_grasp(parts, label["hand"], points[0], normals[0], np.asarray(axis), cage, mpu,
                                  line_centre=np.asarray(line_centre), finger_length=synth["finger_length"],
                                  spec=spec, **options)
    verify = dict(job["verify"])
    builder = articulated_hand_builder(grasp, motors=verify.pop("finger_motors"),
                                       mass_ratio=verify["hand_mass_ratio"], spec=spec)
    seed = verify.pop("seed")
    verify.pop("scale", None)
    verify.pop("finger_length", None)
    result = verify_grasp(parts, builder, mpu, seed, **verify)
    if job["render"]:
        from render_hands import render_grasp

        name = f"{label['object']}_s{label['scale']:g}_{label['sample']}_{label['hand']}_{cage}.png"
        render_grasp(parts, grasp, Path(job["render"]) / name,
                     f"{label['hand']} {cage} on {label['object']}, scale {label['scale']:g}, sample {label['sample']}: "
                     f"{'passed' if result['passed'] else 'failed'}", spec=spec)
    fingers = grasp["fingers"].values()
    return {**label, "passed": bool(result["passed"]), "fell": bool(result["fell"]),
            "decided_by": result["decided_by"], "final_distance": float(result["final_distance"]),
            "steps": int(result["steps"]), "palm_distance_fl": grasp["palm_distance"] / synth["finger_length"],
            "approach_reached": grasp["approach_reached"], "attempts": grasp["approach_attempts"],
            "touching": sum(bool(f["touching"]) for f in fingers),
            "against_finger": sum(bool(f.get("against_finger")) for f in fingers), "fingers": len(grasp["fingers"]),
            "opened_deg": float(np.degrees(sum(abs(v) for v in grasp["opened"].values())))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--hand", required=True)
    parser.add_argument("--cage", required=True, choices=("S2", "S1"))
    parser.add_argument("--rows", default="", help="object:scale,... (default: every Table I row)")
    parser.add_argument("--samples", default="", help="e.g. 1-10 or 1,3 (default: all)")
    parser.add_argument("--set", action="append", help="synthesize.hand KEY=VALUE")
    parser.add_argument("--set-verify", action="append", help="verify KEY=VALUE")
    parser.add_argument("--friction", type=float)
    parser.add_argument("--hands-folder", default=str(ROOT / "data" / "hands"))
    parser.add_argument("--params", default=str(ROOT / "params.yaml"))
    parser.add_argument("--store", default=str(ROOT / "data" / "derived"))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--csv")
    parser.add_argument("--render", help="folder: one PNG per task, the hand after the approach and closed")
    args = parser.parse_args()
    params, base = load_params(Path(args.params), [])
    store = Store(args.store)
    rows = {tuple(r.split(":")) for r in args.rows.split(",") if r}
    samples = parse_samples(args.samples) if args.samples else None
    hand_sets, verify_sets = parse_sets(args.set), parse_sets(args.set_verify)
    if args.friction is not None:
        verify_sets["friction"] = args.friction
    tasks = {t.key: t for t in build_graph(params, base)}
    jobs = []
    for task in tasks.values():
        label = task.label
        if task.stage != "synthesize" or label["hand"] != args.hand or label["cage"] != args.cage:
            continue
        if rows and (label["object"], f"{label['scale']:g}") not in rows:
            continue
        if samples and label["sample"] not in samples:
            continue
        inputs = {}
        for name, source in task.inputs.items():
            if store.check(source.stage, source.key) is not None:
                raise SystemExit(f"{source.name} is not in {args.store}: run the pipeline up to it first")
            inputs[name] = str(store.path(source.stage, source.key))
        verify = next(t for t in tasks.values() if t.stage == "verify" and t.label == label)
        synth = json.loads(json.dumps(task.params))
        synth["hand"].update(hand_sets)
        jobs.append({"label": label, "inputs": inputs, "synthesize": synth, "hands_folder": args.hands_folder,
                     "render": args.render,
                     "verify": {**verify.params, **verify_sets}})
    if args.render:
        Path(args.render).mkdir(parents=True, exist_ok=True)
    if not jobs:
        raise SystemExit("no task matches")
    with cf.ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(replay, jobs))
    import pandas as pd

    table = pd.DataFrame(results).sort_values(["object", "scale", "sample"])
    table["why"] = np.where(table.passed, "pass", np.where(table.fell, "fell", table.decided_by))
    for (obj, scale), group in table.groupby(["object", "scale"], sort=False):
        why = group.why.value_counts().to_dict()
        print(f"{obj:10s} s{scale:g}  {int(group.passed.sum()):2d}/{len(group)}  {why}  palm {group.palm_distance_fl.median():.2f} F_l"
              f"  touching {group.touching.mean():.1f}/{group.fingers.iloc[0]}  against finger {group.against_finger.mean():.1f}"
              f"  opened {group.opened_deg.median():.0f} deg  attempts {group.attempts.mean():.1f}")
    print(f"total {int(table.passed.sum())}/{len(table)} = {100 * table.passed.mean():.1f} %")
    if args.csv:
        table.to_csv(args.csv, index=False)


if __name__ == "__main__":
    main()
