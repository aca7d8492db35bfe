"""Where verify's time goes: each task as the stage runs it against bare Bullet stepping.

    python benchmarks/bench_verify.py [--store data/derived] [--per-cell 2]
        [--out benchmarks/results/bench_verify.csv]

For a representative set of the default experiment's verify tasks (every hand, scales
1, 4 and 8, ``--per-cell`` passing and as many failing ones, as the committed
``reports/results.csv`` says), it times

* **stage**: the verify stage's runner on the cached grasp and parts (reading them, the
  shake test with ``verify.stop`` as in params.yaml, the result file and the recording),
  into a scratch folder;
* **end**: the shake test simulated to the last step (``stop="end"``), core only; its
  ``passed`` must equal the stage's;
* **bare**: the same bodies (built once more, not timed) stepped with
  ``stepSimulation`` alone as many steps as the stage simulated: no contact queries, no
  hold motion, no logging, no Python work between steps; and **bare_full**, the same
  for all the scheduled steps (what Bullet alone needs for the paper's whole test).

``overhead = stage / bare`` is what the project adds to Bullet's own stepping (for a run
stopped early, mostly the fixed cost of building the bodies and writing the result);
``vs_full_bare = stage / bare_full`` compares the task with the full test in bare
Bullet. Tasks run one after the other in this process, as in a pipeline worker, after a
warm-up that leaves hulls and hand files in memory as a worker has them from its second
task of an object and scale on (the first costs 0.1-0.4 s more). Also
written: the simulated and scheduled steps, why the run stopped, and the largest drift
of the hand's reference point from its target in the full run (the margin the early
stop allows for, ``geocage/sim/shake.py``). Run the default experiment first
(``python pipeline.py``) so that the grasps are cached.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from machine import describe

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from geocage.mesh.parts import load_parts  # noqa: E402
from geocage.reporting import recording  # noqa: E402
from geocage.sim import physics  # noqa: E402
from geocage.sim.hand import as_hand_builder
from geocage.sim.shake import build_scene, verify_grasp  # noqa: E402
from geocage.workflow.cache import Store  # noqa: E402
from geocage.workflow.execute import StageContext  # noqa: E402
from geocage.workflow.graph import build_graph
from geocage.workflow.params import load_params  # noqa: E402
from stages import verify as verify_stage  # noqa: E402

SCALES = (1.0, 4.0, 8.0)
HANDS = ("net", "hexapus", "two_finger", "schunk_sdh", "anthropomorphic")


def pick_tasks(tasks, results: pd.DataFrame, per_cell: int) -> list:
    """``per_cell`` passing and ``per_cell`` failing verify tasks per (hand, scale), spread
    over objects and samples, in a fixed order."""
    by_label = {(t.label["object"], int(t.label["sample"]), float(t.label["scale"]), t.label["hand"],
                 t.label["cage"]): t for t in tasks if t.stage == "verify"}
    rows = results[results.hand.isin(HANDS) & results.scale.isin(SCALES)].sort_values(
        ["hand", "scale", "sample", "object", "cage"])
    chosen = []
    for (hand, scale), cell in rows.groupby(["hand", "scale"], sort=True):
        for passed in (True, False):
            subset = cell[cell.passed == passed]
            # one per object first, then the next sample of each
            subset = subset.assign(rank=subset.groupby("object").cumcount()).sort_values(["rank", "object"])
            for row in subset.head(per_cell).itertuples():
                task = by_label.get((row.object, int(row.sample), float(row.scale), row.hand, row.cage))
                if task is not None:
                    chosen.append(task)
    return chosen


def bare_stepping(parts, hand, metres_per_unit: float, steps: int, options: dict) -> tuple[float, float]:
    """Seconds to build the scene (not timed as stepping) and seconds of ``steps`` bare steps."""
    started = time.perf_counter()
    with physics.simulation(gravity=options["gravity"], time_step=options["time_step"],
                            solver_iterations=options["solver_iterations"],
                            contact_breaking_threshold=options["contact_breaking_threshold"] * metres_per_unit) as client:
        build_scene(client, parts, as_hand_builder(hand, options["hand_mass_ratio"]), metres_per_unit,
                    density=options["density"], friction=options["friction"], gravity=options["gravity"],
                    floor_depth=options["floor_depth"], distance_threshold=options["distance_threshold"],
                    max_force_factor=options["max_force_factor"], inset_margin=options["inset_margin"])
        setup = time.perf_counter() - started
        started = time.perf_counter()
        step = physics.p.stepSimulation
        for _ in range(steps):
            step(physicsClientId=client)
        return setup, time.perf_counter() - started


def warm_up(chosen, store: Store) -> None:
    """Fill the worker's in-memory caches as a pipeline worker has them after its first
    task of each object and scale (hulls, insets, mass properties; hand files), so the
    figures are those of the other tasks; the cold first task costs 0.1-0.4 s more."""
    from geocage.hands.library import load_hand

    seen = set()
    for task in chosen:
        dep = task.inputs["grasp"]
        grasp = json.loads((store.path(dep.stage, dep.key) / "grasp.json").read_text())
        parts_dep = task.inputs["parts"]
        key = (parts_dep.key, grasp["metres_per_unit"])
        if key not in seen:
            seen.add(key)
            parts = load_parts(store.path(parts_dep.stage, parts_dep.key) / "parts.npz")
            with physics.simulation() as client:
                physics.create_convex_body(client, parts, metres_per_unit=grasp["metres_per_unit"],
                                           density=task.params["density"], friction=task.params["friction"],
                                           inset_margin=task.params["inset_margin"])
        if grasp["hand"] != "net":
            load_hand(grasp["hand"])


def time_task(task, store: Store, scratch: Path) -> dict:
    inputs = {name: store.path(dep.stage, dep.key) for name, dep in task.inputs.items()}
    out = scratch / task.key
    out.mkdir()
    rec = recording.open_recording(out / "recording.rrd", task.label["object"])
    ctx = StageContext("verify", task.label, task.params, task.context, inputs, out, rec)
    started = time.perf_counter()
    try:
        verify_stage.run(ctx)
    finally:
        recording.close_recording(rec)
    stage_time = time.perf_counter() - started
    result = json.loads((out / "result.json").read_text())

    grasp = json.loads((inputs["grasp"] / "grasp.json").read_text())
    parts = load_parts(inputs["parts"] / "parts.npz")
    params = task.params
    options = {k: v for k, v in params.items() if k not in ("seed", "scale", "finger_length", "finger_motors", "stop")}
    mpu = grasp["metres_per_unit"]
    started = time.perf_counter()
    full = verify_grasp(parts, verify_stage.hand_of(grasp, params), mpu, params["seed"], stop="end",
                        record=True, **options)
    end_time = time.perf_counter() - started
    positions = full["timeline"]["hand_position"]
    drift = float(np.linalg.norm(positions - positions[0], axis=1).max()) if task.label["hand"] else 0.0
    setup, bare = bare_stepping(parts, verify_stage.hand_of(grasp, params), mpu, result["steps"], options)
    if result["steps"] < result["scheduled_steps"]:
        _, bare_full = bare_stepping(parts, verify_stage.hand_of(grasp, params), mpu, result["scheduled_steps"],
                                     options)
    else:
        bare_full = bare
    return {**{k: task.label[k] for k in ("object", "scale", "sample", "hand", "cage")},
            "passed": result["passed"], "passed_end": full["passed"], "decided_by": result["decided_by"],
            "steps": result["steps"], "scheduled_steps": result["scheduled_steps"],
            "stage_s": round(stage_time, 4), "end_s": round(end_time, 4), "bare_s": round(bare, 4),
            "bare_full_s": round(bare_full, 4), "setup_s": round(setup, 4),
            "overhead": round(stage_time / max(bare, 1e-9), 3),
            "vs_full_bare": round(stage_time / max(bare_full, 1e-9), 3),
            "max_drift_mm": round(1000 * drift, 3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--params", default=str(ROOT / "params.yaml"))
    parser.add_argument("--store", default=str(ROOT / "data" / "derived"))
    parser.add_argument("--results", default=str(ROOT / "reports" / "results.csv"),
                        help="which tasks pass and fail (picks the set)")
    parser.add_argument("--per-cell", type=int, default=2)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_verify.csv"))
    args = parser.parse_args()
    params, base = load_params(Path(args.params))
    store = Store(Path(args.store))
    tasks = build_graph(params, base)
    chosen = pick_tasks(tasks, pd.read_csv(args.results), args.per_cell)
    missing = [t.name for t in chosen for dep in t.inputs.values() if store.check(dep.stage, dep.key) is not None]
    if missing:
        raise SystemExit(f"inputs not cached for {len(missing)} task(s), e.g. {missing[0]}: run the pipeline first")
    warm_up(chosen, store)
    rows = []
    with tempfile.TemporaryDirectory(prefix="geocage_bench_verify_") as scratch:
        for number, task in enumerate(chosen, 1):
            row = time_task(task, store, Path(scratch))
            rows.append(row)
            print(f"[{number}/{len(chosen)}] {task.name}: {row['stage_s']:.2f} s, {row['steps']} steps "
                  f"({row['decided_by']}), bare {row['bare_s']:.2f} s, overhead {row['overhead']:.2f}", flush=True)
    table = pd.DataFrame(rows)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False)
    print(f"\n{describe()}; {len(table)} tasks; written to {args.out}")
    flips = table[table.passed != table.passed_end]
    print(f"passed differs between stop=decided and stop=end in {len(flips)} task(s)")
    summary = table.groupby("hand").agg(tasks=("stage_s", "size"), median_overhead=("overhead", "median"),
                                        median_vs_full_bare=("vs_full_bare", "median"),
                                        median_overhead_run_to_end=("overhead", lambda x: x[
                                            table.loc[x.index, "decided_by"] == "end"].median()),
                                        median_stage_s=("stage_s", "median"), max_stage_s=("stage_s", "max"),
                                        median_end_s=("end_s", "median"), median_setup_s=("setup_s", "median"),
                                        max_drift_mm=("max_drift_mm", "max"))
    print(summary.round(3).to_string())


if __name__ == "__main__":
    main()
