"""Wall time of hand synthesis (placement + autoclose) and the caging test.

For every hand and each of its cages, on three objects at scale 1 (bounding radius 1,
metres_per_unit = F_l / pi, F_l = 0.155 m): a unit icosphere, a cube of bounding
radius 1 and the project's dumbbells (three convex parts: two balls and the bar),
grasped at the top (normal +z, major axis x, along the dumbbells' bar). One
``geocage.grasp.synthesis.synthesize_hand_grasp`` then one ``geocage.sim.shake.verify_grasp``
(1000 steps, default parameters) with ``articulated_hand_builder``; repeated
``--repeats`` times with seeds 0, 1, ... (one CSV row each; the summary
printed is the median). Target: synthesize + verify < 3 s.

Writes ``benchmarks/results/bench_hands.csv`` with the machine (CPU model, cores).
Run from the repository root::

    python benchmarks/bench_hands.py               # all hands, ~30 s
    python benchmarks/bench_hands.py hexapus       # a subset
    python benchmarks/bench_hands.py --finger-collisions --out /tmp/fc.csv
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import trimesh
from machine import cpu_model, write_rows

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from geocage.grasp.closed import articulated_hand_builder
from geocage.grasp.synthesis import synthesize_hand_grasp  # noqa: E402
from geocage.hands.library import load_hand  # noqa: E402
from geocage.hands.spec import HAND_NAMES  # noqa: E402
from geocage.mesh.shapes import dumbbell_parts  # noqa: E402
from geocage.sim.shake import verify_grasp  # noqa: E402

FINGER_LENGTH = 0.155
SCALE = 1


def objects() -> dict:
    """name -> (parts, grasp point) in object units."""
    ball = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    half = 1.0 / np.sqrt(3.0)
    box = trimesh.creation.box(extents=[2 * half] * 3)
    dumbbells = dumbbell_parts()
    return {"sphere": ([(ball.vertices, ball.faces)], np.array([0.0, 0.0, 1.0])),
            "box": ([(box.vertices, box.faces)], np.array([0.0, 0.0, half])),
            "dumbbells": (dumbbells, np.array([0.0, 0.0, 0.12 / 1.05]))}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("hands", nargs="*", default=list(HAND_NAMES))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--finger-collisions", action="store_true",
                        help="synthesize with finger_collisions=True")
    parser.add_argument("--out", default=str(ROOT / "benchmarks/results/bench_hands.csv"))
    args = parser.parse_args(argv)
    metres_per_unit = SCALE * FINGER_LENGTH / np.pi
    machine = {"cpu": cpu_model(), "cores": os.cpu_count(), "python": platform.python_version()}
    print(f"machine: {machine['cpu']}, {machine['cores']} cores, Python {machine['python']}")

    rows = []
    for hand in args.hands:
        spec = load_hand(hand)
        for cage in spec.cages:
            for name, (parts, point) in objects().items():
                synth, verify, total = [], [], []
                for repeat in range(args.repeats):
                    started = time.perf_counter()
                    grasp = synthesize_hand_grasp(parts, hand, point, np.array([0.0, 0.0, 1.0]),
                                                  np.array([1.0, 0.0, 0.0]), cage, metres_per_unit,
                                                  finger_length=FINGER_LENGTH, spec=spec,
                                                  finger_collisions=args.finger_collisions)
                    middle = time.perf_counter()
                    result = verify_grasp(parts, articulated_hand_builder(grasp, spec=spec),
                                          metres_per_unit, seed=repeat)
                    ended = time.perf_counter()
                    synth.append(middle - started)
                    verify.append(ended - middle)
                    total.append(ended - started)
                    row = {"hand": hand, "cage": cage, "object": name, "scale": SCALE,
                           "finger_collisions": args.finger_collisions,
                           "repeat": repeat, "synthesize_s": round(middle - started, 4),
                           "verify_s": round(ended - middle, 4),
                           "total_s": round(ended - started, 4),
                           "close_iterations": grasp["close_iterations"],
                           "all_fingers_closed": grasp["all_fingers_closed"],
                           "min_distance_mm": round(1000 * grasp["min_distance"], 4),
                           "passed": result["passed"], "fell": result["fell"],
                           "steps": result["steps"], **machine}
                    rows.append(row)
                print(f"{hand:16s} {cage} {name:6s} synthesize {np.median(synth):.3f} s  "
                      f"verify {np.median(verify):.3f} s  total {np.median(total):.3f} s "
                      f"(max {max(total):.3f})  passed {sum(r['passed'] for r in rows[-args.repeats:])}"
                      f"/{args.repeats}")
    out = Path(args.out)
    write_rows(out, rows, lineterminator="\r\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
