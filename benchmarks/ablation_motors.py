"""Ablation: the same grasps held by joints that keep their closed angles, or by the hands' own motors.

    python benchmarks/ablation_motors.py [--params params.yaml] [--jobs 2] [--store data/derived]

The Table I run holds every finger joint at its closed angle with a torque limit far above
any load (``verify.finger_motors: rigid``): a cage is a property of the hand's closed
configuration, and the paper's 38-46 % for the Schunk SDH on objects of up to tens of kg
need fingers that do not give way. This script reruns only ``verify`` on the same cached
grasps with ``verify.finger_motors: spec``, each joint limited to its hand file's torque
(the SDH's datasheet: 2.1 N m proximal, 1.4 N m distal; 100 N m, our choice, for the
simulated hands), and writes ``reports/motor_ablation.md``: per hand and cage, the passes
both ways, and per scale for the SDH (the objects weigh about 0.04-0.09 kg at scale 1
and 2.4-48 kg at scales 3-8). Run the default experiment first (``python pipeline.py``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import pandas as pd
from ablation import ablation_parser, run_pipeline, verify_table

from geocage.cache import Store
from geocage.reports import HAND_TITLES, wilson_interval

MODES = ("rigid", "spec")


def main() -> None:
    args = ablation_parser(__doc__).parse_args()
    with tempfile.TemporaryDirectory(prefix="geocage_motors_") as scratch:
        run_pipeline(args.params, args.store, scratch, args.jobs, "verify.finger_motors=spec", until="verify")
    store = Store(args.store)
    table = pd.concat([verify_table(Path(args.params), store, [f"verify.finger_motors={mode}"]).assign(motors=mode)
                       for mode in MODES], ignore_index=True)
    table = table[table.hand != "net"]  # a net has no joints
    out = Path(args.reports) / "motor_ablation.md"
    out.write_text(report(table))
    print(f"wrote {out}")


def cell(k: int, n: int) -> str:
    low, high = wilson_interval(k, n)
    return f"{k}/{n} ({100 * k / n:.0f} %; {100 * low:.0f}–{100 * high:.0f})"


def report(table: pd.DataFrame) -> str:
    keys = ["object", "scale", "sample", "hand", "cage"]
    wide = table.pivot_table(index=keys, columns="motors", values="passed", aggfunc="first").reset_index()
    lines = ["# Motor ablation: joints that hold, or the hands' own torques", "",
             "Made by `python benchmarks/ablation_motors.py`: every articulated-hand grasp of the default Table I "
             "run verified again, unchanged, with each finger joint limited to its hand file's torque "
             "(`verify.finger_motors: spec`; the Schunk SDH's datasheet 2.1 N·m proximal and 1.4 N·m distal, "
             "100 N·m, our choice, for the hexapus, 2-finger and anthropomorphic hands) instead of joints that "
             "hold their closed angles (`rigid`, the Table I run). Passes with 95 % Wilson intervals.", "",
             "| cage | hand | rigid (Table I) | spec (hand files' torques) | pass rigid, fail spec |",
             "|---|---|---|---|---|"]
    for (cage, hand), part in wide.groupby(["cage", "hand"], sort=True):
        n = len(part)
        rigid, spec = int(part["rigid"].sum()), int(part["spec"].sum())
        lost = int((part["rigid"] & ~part["spec"]).sum())
        lines.append(f"| {cage} | {HAND_TITLES.get(hand, hand)} | {cell(rigid, n)} | {cell(spec, n)} | {lost} |")
    lines += ["", "The Schunk SDH per scale (both cages; the objects weigh about 0.04–0.09 kg at scale 1, 2.5 kg "
              "(the bunny) at 3, 2.4–4.7 kg at 4 and 20–48 kg at 8):", "", "| scale | rigid | spec |", "|---|---|---|"]
    sdh = wide[wide.hand == "schunk_sdh"]
    for scale, part in sdh.groupby("scale", sort=True):
        lines.append(f"| {scale:g} | {cell(int(part['rigid'].sum()), len(part))} | "
                     f"{cell(int(part['spec'].sum()), len(part))} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
