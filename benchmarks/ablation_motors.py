"""Ablation: the same grasps held by joints that keep their closed angles, by the hands' own
motors, or squeezed.

    python benchmarks/ablation_motors.py [--params params.yaml] [--jobs 2] [--store data/derived]

The Table I run holds every finger joint at its closed angle with a torque limit far above
any load (``verify.finger_motors: rigid``): a cage is a property of the hand's closed
configuration, and the paper's 38-46 % for the Schunk SDH on objects of up to tens of kg
need fingers that do not give way. This script reruns only ``verify``, for the articulated
hands, on the same cached grasps with

* ``verify.finger_motors: spec``: each joint limited to its hand file's torque (the SDH's
  datasheet: 2.1 N m proximal, 1.4 N m distal; 100 N m, our choice, for the simulated hands);
* ``verify.finger_motors: squeeze``: rigid's torque limits, every closing joint driven
  0.2 rad (``geocage.grasp.synthesis.SQUEEZE_RAD``) past its closed angle, so the fingers press on
  the object: a friction grasp, which the Table I verdict rules out (the hands issue: no
  success from squeezing harder than the closed pose needs);

and writes ``reports/motor_ablation.md``: per hand and cage, the passes each way against the
paper's mean over Table I's rows, and per scale for the SDH (the objects weigh about
0.04-0.09 kg at scale 1 and 2.4-48 kg at scales 3-8). Run the default experiment first
(``python pipeline.py``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import pandas as pd
from ablation import ablation_parser, run_pipeline, verify_table

from geocage.reporting.tables import HAND_TITLES, wilson_interval
from geocage.workflow.cache import Store
from geocage.workflow.graph import PAPER_TABLE
from geocage.workflow.params import load_params

MODES = ("rigid", "spec", "squeeze")


def articulated_hands(params: Path) -> list[str]:
    loaded, _ = load_params(params, [])
    return sorted({hand for cage in ("S2", "S1") for hand in getattr(loaded.hands, cage) if hand != "net"})


def main() -> None:
    args = ablation_parser(__doc__).parse_args()
    hands = articulated_hands(Path(args.params))
    with tempfile.TemporaryDirectory(prefix="geocage_motors_") as scratch:
        for mode in MODES[1:]:  # a net has no joints: its tasks would only repeat the Table I run's
            run_pipeline(args.params, args.store, Path(scratch) / mode, args.jobs, f"verify.finger_motors={mode}",
                         until="verify", where="hand=" + "|".join(hands))
    store = Store(args.store)
    table = pd.concat([verify_table(Path(args.params), store, [f"verify.finger_motors={mode}"], hands=hands)
                       .assign(motors=mode) for mode in MODES], ignore_index=True)
    out = Path(args.reports) / "motor_ablation.md"
    out.write_text(report(table, pd.read_csv(PAPER_TABLE)))
    print(f"wrote {out}")


def cell(k: int, n: int) -> str:
    low, high = wilson_interval(k, n)
    return f"{k}/{n} ({100 * k / n:.0f} %; {100 * low:.0f}–{100 * high:.0f})"


def paper_mean(paper: pd.DataFrame, hand: str, cage: str) -> str:
    column = f"{hand}_{cage}"
    return f"{100 * paper[column].mean():.1f} %" if column in paper else "–"


def report(table: pd.DataFrame, paper: pd.DataFrame) -> str:
    keys = ["object", "scale", "sample", "hand", "cage"]
    wide = table.pivot_table(index=keys, columns="motors", values="passed", aggfunc="first").reset_index()
    lines = ["# Motor ablation: joints that hold, the hands' own torques, or a squeeze", "",
             "Made by `python benchmarks/ablation_motors.py`: every articulated-hand grasp of the default Table I "
             "run verified again, unchanged, with its finger joints driven three ways. `rigid` (the Table I run): "
             "each joint holds its closed angle with a torque limit far above any load, so the hand keeps the "
             "configuration a cage is defined for and presses on nothing. `spec`: each joint limited to its "
             "hand file's torque (the Schunk SDH's datasheet 2.1 N·m proximal and 1.4 N·m distal; 100 N·m, "
             "our choice, for the hexapus, 2-finger and anthropomorphic hands). `squeeze`: rigid's limits, but "
             "every closing joint driven 0.2 rad past its closed angle, so a finger that touches presses on the "
             "object: a friction grasp, which the Table I verdict rules out. Passes with 95 % Wilson intervals; "
             "the paper's column is its mean over Table I's 12 rows of that hand and cage.", "",
             "| cage | hand | rigid (Table I) | spec (hand files' torques) | squeeze (0.2 rad past closed) "
             "| paper | pass rigid, fail spec | pass squeeze, fail rigid | pass rigid, fail squeeze |",
             "|---|---|---|---|---|---|---|---|---|"]
    for (cage, hand), part in wide.groupby(["cage", "hand"], sort=True):
        n = len(part)
        rigid, spec, squeeze = (part[mode].astype(bool) for mode in MODES)
        lines.append(f"| {cage} | {HAND_TITLES.get(hand, hand)} | {cell(int(rigid.sum()), n)} | "
                     f"{cell(int(spec.sum()), n)} | {cell(int(squeeze.sum()), n)} | {paper_mean(paper, hand, cage)} | "
                     f"{int((rigid & ~spec).sum())} | {int((squeeze & ~rigid).sum())} | "
                     f"{int((rigid & ~squeeze).sum())} |")
    lines += ["", "Per object and scale, all articulated hands and both cages (rigid / squeeze):", "",
              "| object | scale | rigid | squeeze |", "|---|---|---|---|"]
    for (obj, scale), part in wide.groupby(["object", "scale"], sort=False):
        lines.append(f"| {obj} | {scale:g} | {int(part['rigid'].sum())}/{len(part)} | "
                     f"{int(part['squeeze'].sum())}/{len(part)} |")
    lines += ["", "The Schunk SDH per scale (both cages; the objects weigh about 0.04–0.09 kg at scale 1, 2.5 kg "
              "(the bunny) at 3, 2.4–4.7 kg at 4 and 20–48 kg at 8):", "",
              "| scale | rigid | spec | squeeze |", "|---|---|---|---|"]
    sdh = wide[wide.hand == "schunk_sdh"]
    for scale, part in sdh.groupby("scale", sort=True):
        lines.append(f"| {scale:g} | " + " | ".join(cell(int(part[mode].sum()), len(part)) for mode in MODES) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
