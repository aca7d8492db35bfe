"""The caging certificate against its budget and planner, on a subset of the Table I grasps.

    python benchmarks/bench_certify.py [--per-group 4] [--budgets 1,2,5,10]
        [--planners RRTConnect,RRT,KPIECE1,BITstar,AORRTC] [--planner-budget 1] [--jobs 2]
        [--out benchmarks/results/bench_certify.csv]
    python benchmarks/bench_certify.py --cost

Reads the grasps and shake-test results of the default run from the store (run
``python pipeline.py --until verify`` first). Per hand and cage it takes up to
``--per-group`` grasps whose object the shake test dropped (to the floor, or below the
hand's reach for good) and as many it held
(chosen with a fixed seed), and runs :func:`geocage.sim.escape.certify_grasp` on each with
the default planner at every budget (seconds for the whole search, rollouts included; no
check budget), and with every planner at ``--planner-budget``. Writes
one row per (grasp, planner, budget) and prints, per budget and planner, the share of
dropped grasps for which an escape was found, the share of held grasps with one, and the
median search time.

``--cost`` reads every task's wall time (meta.json) of the run from the store and prints
the certify stage's summed time against that of all other stages: the share the
certificate adds to a cold full run (all tasks run on the same workers).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from geocage.workflow.cache import Store  # noqa: E402
from geocage.workflow.graph import build_graph  # noqa: E402
from geocage.workflow.params import load_params  # noqa: E402


def run_one(job: dict) -> dict:
    from geocage.grasp.closed import hand_from_grasp
    from geocage.mesh.parts import load_parts
    from geocage.sim.escape import certify_grasp

    grasp = json.loads((Path(job["grasp"]) / "grasp.json").read_text())
    parts = load_parts(Path(job["parts"]) / "parts.npz")
    # the budget in seconds, as the issue asks (the pipeline's own budget is in state checks)
    options = {**job["certify"], "time_limit": job["budget"], "max_checks": None, "planner": job["planner"]}
    options.pop("seed")
    hand = hand_from_grasp(grasp)
    if hand is None:  # a net synthesize could not place: nothing holds the object (as stages/certify.py)
        result = {"outcome": "escaped", "found_by": "no hand (the net could not be placed)", "lift": 0.0,
                  "checks": 0, "rollout_steps": 0, "search_time": 0.0, "energy_time": 0.0}
    else:
        result = certify_grasp(parts, hand, grasp["metres_per_unit"], job["certify"]["seed"], **options)
    return {**job["label"], "shake": job["shake"], "planner": job["planner"], "budget": job["budget"],
            "outcome": result["outcome"], "found_by": result["found_by"], "lift": result["lift"],
            "checks": result["checks"], "rollout_steps": result["rollout_steps"],
            "search_time": result["search_time"], "energy_time": result["energy_time"]}


def cost(params: Path, store: Store) -> None:
    """Summed task time (meta.json wall_time) per stage of every task of the run."""
    loaded, base = load_params(params, [])
    rows = []
    for task in build_graph(loaded, base):
        if store.check(task.stage, task.key) is not None:
            raise SystemExit(f"{task.name} is not in the store: run `python pipeline.py` first")
        meta = json.loads((store.path(task.stage, task.key) / "meta.json").read_text())
        rows.append({"stage": task.stage, "hand": task.label.get("hand"), "cage": task.label.get("cage"),
                     "wall_time_s": meta["wall_time"]})
    table = pd.DataFrame(rows)
    by_stage = table.groupby("stage", sort=False)["wall_time_s"].agg(["sum", "median", "max", "size"])
    print(by_stage.round(2).to_string())
    certify = float(by_stage.loc["certify", "sum"])
    rest = float(by_stage["sum"].sum()) - certify
    print(f"certify: {certify:.0f} s of task time against {rest:.0f} s for all other stages of a cold run: "
          f"+{100 * certify / rest:.0f} % (target: at most +50 %)")
    hands = table[table["stage"] == "certify"].groupby(["hand", "cage"])["wall_time_s"].agg(["sum", "median", "max"])
    print(hands.round(2).to_string())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cost", action="store_true", help="only the certify stage's share of the last run's time")
    parser.add_argument("--params", default=str(ROOT / "params.yaml"))
    parser.add_argument("--store", default=str(ROOT / "data" / "derived"))
    parser.add_argument("--per-group", type=int, default=4)
    parser.add_argument("--budgets", default="1,2,5,10")
    parser.add_argument("--planners", default="RRTConnect,RRT,KPIECE1,BITstar,AORRTC")
    parser.add_argument("--planner-budget", type=float, default=1.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_certify.csv"))
    args = parser.parse_args()
    if args.cost:
        cost(Path(args.params), Store(args.store))
        return
    params, base = load_params(Path(args.params), [])
    store = Store(args.store)
    tasks = build_graph(params, base)
    certify = {tuple(t.label.values()): t for t in tasks if t.stage == "certify"}
    candidates = []
    for task in tasks:
        if task.stage != "verify":
            continue
        if store.check(task.stage, task.key) is not None:
            raise SystemExit(f"{task.name} is not in {args.store}: run `python pipeline.py --until verify` first")
        result = json.loads((store.path(task.stage, task.key) / "result.json").read_text())
        # dropped: on the floor, or below the hand's reach for good (where verify stops)
        dropped = result["fell"] or result["decided_by"] in ("floor", "reach")
        shake = "held" if result["passed"] else ("dropped" if dropped else "other")
        if shake == "other":
            continue
        inputs = {name: str(store.path(t.stage, t.key)) for name, t in task.inputs.items()}
        candidates.append({"label": task.label, "shake": shake, **inputs,
                           "certify": certify[tuple(task.label.values())].params})
    rng = np.random.default_rng(args.seed)
    chosen = []
    frame = pd.DataFrame([{**c["label"], "shake": c["shake"], "index": i} for i, c in enumerate(candidates)])
    for _, group in frame.groupby(["hand", "cage", "shake"], sort=True):
        take = rng.permutation(group["index"].to_numpy())[: args.per_group]
        chosen += [candidates[i] for i in sorted(take)]
    budgets = [float(b) for b in args.budgets.split(",")]
    planners = args.planners.split(",")
    default = params.certify.planner
    jobs = [{**c, "planner": default, "budget": b} for c in chosen for b in budgets]
    jobs += [{**c, "planner": pl, "budget": args.planner_budget} for c in chosen for pl in planners
             if not (pl == default and args.planner_budget in budgets)]
    print(f"{len(chosen)} grasps, {len(jobs)} searches", flush=True)
    with cf.ProcessPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(run_one, jobs))
    table = pd.DataFrame(rows)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False, float_format="%.6g")
    table["escaped"] = table["outcome"] == "escaped"
    summary = table.groupby(["planner", "budget", "shake"]).agg(
        n=("escaped", "size"), escape_share=("escaped", "mean"), median_time=("search_time", "median")).unstack("shake")
    print(summary.round(3).to_string())
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
