"""A picture of a caging certificate: the fixed, closed hand and the object along its escape.

    python benchmarks/render_escape.py data/derived/certify/KEY --out reports/figures/escape.png [--title T]

Reads the certify artefact (``certificate.json``), the grasp and the convex parts it was
made from (from the same store, via ``meta.json``), and renders with PyBullet's
TinyRenderer (DIRECT mode): the hand at its closed angles (a net as its spheres) and the
object at the start (blue) and at three states of the escape path up to where it leaves
the hand's reach (lighter, then orange), from two cameras. Without an escape it shows the
object where the hand holds it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pybullet as p

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from render_hands import add_visual_mesh, render  # noqa: E402

from geocage.grasp.synthesis import load_hand_body, set_joint_angles  # noqa: E402
from geocage.hands.library import load_hand  # noqa: E402
from geocage.mesh.parts import load_parts  # noqa: E402
from geocage.sim import physics  # noqa: E402
from geocage.sim.escape import interpolate_path, object_frames  # noqa: E402

COLOURS = [(0.35, 0.55, 0.95, 1.0), (0.55, 0.75, 0.95, 1.0), (0.95, 0.80, 0.45, 1.0), (0.95, 0.55, 0.25, 1.0)]
NET_COLOUR = (0.25, 0.35, 0.85, 1.0)


def escape_states(certificate: dict, count: int = 3) -> list[tuple[np.ndarray, np.ndarray]]:
    """Object-frame poses (metres) to draw: the start, then ``count`` states evenly along the
    path up to the first state out of the hand's reach."""
    inertial = certificate["object_inertial_frame"]
    if certificate["path"] is None:
        centres = np.array([certificate["start"]["position"]])
        quaternions = np.array([certificate["start"]["quaternion"]])
    else:
        centres, quaternions = interpolate_path(np.array(certificate["path"]["positions"]),
                                                np.array(certificate["path"]["quaternions"]), 24)
    positions, orientations = object_frames(centres, quaternions, np.array(inertial["center_of_mass"]),
                                            np.array(inertial["principal_axes"]))
    if len(positions) == 1:
        return [(positions[0], orientations[0])]
    start = centres[0]
    outer = certificate["reach"] + certificate["object_radius"]
    # the hand's reference point is unknown here; the start lies within reach of it, so a
    # centre 0.75 R from the start is about where the object is getting out
    far = np.flatnonzero(np.linalg.norm(centres - start, axis=1) > 0.75 * outer)
    last = int(far[0]) if len(far) else len(centres) - 1
    picks = np.unique(np.linspace(0, last, count + 1).round().astype(int))
    return [(positions[i], orientations[i]) for i in picks]


def draw(certify_folder: Path, out: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    store = certify_folder.parent.parent
    meta = json.loads((certify_folder / "meta.json").read_text())
    certificate = json.loads((certify_folder / "certificate.json").read_text())
    grasp = json.loads((store / "synthesize" / meta["inputs"]["grasp"] / "grasp.json").read_text())
    parts = load_parts(store / "decompose" / meta["inputs"]["parts"] / "parts.npz")
    mpu = grasp["metres_per_unit"]
    states = escape_states(certificate)
    images = []
    with physics.simulation(gravity=0.0) as client:
        if grasp["hand"] == "net":
            centres = np.asarray(grasp["spheres"]["centres"]) * mpu
            radius = float(np.mean(grasp["spheres"]["radii"])) * mpu
            shape = p.createVisualShape(p.GEOM_SPHERE, radius=radius, rgbaColor=list(NET_COLOUR),
                                        physicsClientId=client)
            for chunk in range(0, len(centres), 256):
                p.createMultiBody(0.0, -1, shape, batchPositions=centres[chunk:chunk + 256].tolist(),
                                  physicsClientId=client)
        else:
            spec = load_hand(grasp["hand"])
            body, indices = load_hand_body(client, spec, grasp["finger_length"],
                                           position=np.array(grasp["base_position"]),
                                           orientation=np.array(grasp["base_orientation"]), fixed_base=True)
            set_joint_angles(client, body, indices, dict(zip(grasp["joint_names"], grasp["joint_angles"])))
        for (position, orientation), colour in zip(states, COLOURS):
            body = add_visual_mesh(client, parts, mpu, colour)
            p.resetBasePositionAndOrientation(body, position.tolist(), orientation.tolist(), physicsClientId=client)
        points = np.array([s[0] for s in states])
        centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
        size = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))) + 4.0 * mpu
        for yaw, pitch in ((35.0, -20.0), (125.0, 10.0)):
            images.append(render(client, centre, distance=1.2 * size, yaw=yaw, pitch=pitch))
    figure, axes = plt.subplots(1, 2, figsize=(10.4, 4.3))
    for ax, image in zip(axes, images):
        ax.imshow(image)
        ax.axis("off")
    lift = certificate["lift"]
    outcome = certificate["outcome"] + ("" if lift is None else f", escape-energy bound: lift {lift * 1000:.1f} mm")
    figure.suptitle(f"{title}\n{outcome} (blue: the grasp; lighter, then orange: along the escape)", fontsize=10)
    figure.tight_layout()
    figure.savefig(out, dpi=100, metadata={"Software": None})
    plt.close(figure)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="a certify artefact folder")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--title", default="")
    args = parser.parse_args(argv)
    meta = json.loads((args.folder / "meta.json").read_text())
    label = meta["label"]
    draw(args.folder, args.out, args.title or f"{label['hand']} {label['cage']} on {label['object']}, "
         f"sample {label['sample']}, scale {label['scale']:g}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
