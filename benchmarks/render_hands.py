"""Pictures of each hand before and after closing on an object, like the paper's Fig. 6 and 8.

For every hand and each of its cages: synthesize a grasp at scale 1 (S2 on a unit
sphere, S1 around the bar of the dumbbells, both grasped from the top, the approach line
through the object's centre as the ball placement puts it), then render the hand after
the approach (its preshape, opened where the approach opened it) and after autoclose,
with the object, with PyBullet's TinyRenderer in DIRECT mode (no display needed). One
PNG per hand, a row per cage, in ``reports/figures/hand_<name>.png``.

``--grasp`` renders grasps of a pipeline run instead (synthesize artefact folders; the
object's convex parts are read from the store), for the pictures of typical failures; a
net of points is drawn as its spheres, from two sides::

    python benchmarks/render_hands.py              # all four hands, ~10 s
    python benchmarks/render_hands.py hexapus
    python benchmarks/render_hands.py --grasp data/derived/synthesize/KEY --out reports/figures/x.png
    python benchmarks/render_hands.py --row cup,4,1,net,S2 --out x.png   # a row of reports/results.csv
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pybullet as p
import trimesh
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from geocage.grasp.synthesis import load_hand_body, set_joint_angles, synthesize_hand_grasp  # noqa: E402
from geocage.hands.library import load_hand  # noqa: E402
from geocage.hands.spec import HAND_NAMES  # noqa: E402
from geocage.mesh.shapes import dumbbell_parts  # noqa: E402
from geocage.sim import physics  # noqa: E402
from geocage.workflow.params import HandOptions  # noqa: E402

FINGER_LENGTH = 0.155
METRES_PER_UNIT = FINGER_LENGTH / np.pi  # scale 1
OBJECT_COLOUR = (0.55, 0.75, 0.95, 1.0)
CLOSE_UP_RATIO = 1.5  # an object more than this many times the hand's size: the picture frames the hand, from behind it


def sphere_parts():
    ball = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    return [(ball.vertices, ball.faces)]



# cage -> (object name, parts, grasp point, normal, major axis), object units
# camera per cage: (yaw, pitch) in degrees; S1 is seen from below, to show the wrap
CAMERAS = {"S2": (35.0, -20.0), "S1": (50.0, 25.0)}
SCENES = {
    "S2": ("sphere", sphere_parts, [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
    "S1": ("dumbbells", dumbbell_parts, [0.0, 0.0, 0.12 / 1.05], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
}


def add_visual_mesh(client: int, parts, metres_per_unit: float, colour) -> int:
    """A static, visual-only body showing the object's parts (metres)."""
    mesh = trimesh.util.concatenate([trimesh.Trimesh(v * metres_per_unit, f) for v, f in parts])
    mesh.unmerge_vertices()  # flat shading: one normal per face corner
    shape = p.createVisualShape(p.GEOM_MESH, vertices=mesh.vertices.tolist(),
                                indices=mesh.faces.reshape(-1).tolist(),
                                normals=mesh.vertex_normals.tolist(), rgbaColor=list(colour),
                                physicsClientId=client)
    return p.createMultiBody(0.0, -1, shape, physicsClientId=client)


def render(client: int, target, *, distance: float, yaw: float, pitch: float,
           width: int = 720, height: int = 540, eye=None) -> np.ndarray:
    """RGB image (height, width, 3) uint8 from an orbit camera about ``target`` (or from
    ``eye``, metres, looking at ``target`` with z up)."""
    if eye is None:
        view = p.computeViewMatrixFromYawPitchRoll(list(target), distance, yaw, pitch, 0.0, 2,
                                                   physicsClientId=client)
    else:
        view = p.computeViewMatrix(list(map(float, eye)), list(map(float, target)), [0.0, 0.0, 1.0],
                                   physicsClientId=client)
    projection = p.computeProjectionMatrixFOV(40.0, width / height, 0.01, 5.0,
                                              physicsClientId=client)
    _, _, rgba, _, _ = p.getCameraImage(width, height, view, projection,
                                        renderer=p.ER_TINY_RENDERER,
                                        lightDirection=[0.4, -0.6, 1.0], shadow=1,
                                        physicsClientId=client)
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]


def before_closing(grasp: dict) -> dict:
    """Joint angles after the approach: the preshape, opened where the approach opened it."""
    return {name: grasp["preshape"][name] - grasp.get("opened", {}).get(name, 0.0) for name in grasp["joint_names"]}


def picture(parts, grasp: dict, angles: dict, metres_per_unit: float, yaw: float, pitch: float,
            spec=None) -> np.ndarray:
    spec = load_hand(grasp["hand"]) if spec is None else spec
    with physics.simulation(gravity=0.0) as client:
        add_visual_mesh(client, parts, metres_per_unit, OBJECT_COLOUR)
        body, indices = load_hand_body(client, spec, grasp["finger_length"],
                                       position=np.array(grasp["base_position"]),
                                       orientation=np.array(grasp["base_orientation"]),
                                       fixed_base=True)
        set_joint_angles(client, body, indices, angles)
        low, high = physics.aabb(client, body)
        approach = Rotation.from_quat(grasp["base_orientation"]).apply([0.0, 0.0, 1.0])
        return framed(client, parts, metres_per_unit, low, high, approach, yaw, pitch)


def framed(client: int, parts, metres_per_unit: float, low, high, approach, yaw: float, pitch: float) -> np.ndarray:
    """Render the scene around the object and the hand (box ``low``, ``high``, metres); when the
    object is far larger than the hand (scales 4 and 8), around the hand alone, seen from
    behind it along its approach direction ``approach`` (3,), tilted, so the object does not hide it."""
    if not close_up(parts, metres_per_unit, low, high):
        object_low, object_high = object_box(parts, metres_per_unit)
        return orbit(client, np.minimum(low, object_low), np.maximum(high, object_high), yaw, pitch)
    hand_size = float(np.linalg.norm(np.asarray(high) - np.asarray(low)))
    centre = 0.5 * (np.asarray(low) + np.asarray(high))
    back = -np.asarray(approach, dtype=float) / np.linalg.norm(approach)
    side = np.cross(back, [0.0, 0.0, 1.0])
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-6 else np.array([1.0, 0.0, 0.0])
    direction = back + 0.6 * side + 0.3 * np.array([0.0, 0.0, 1.0])
    eye = centre + 1.6 * hand_size * direction / np.linalg.norm(direction)
    return render(client, centre, distance=0.0, yaw=yaw, pitch=pitch, eye=eye)


def hand_pictures(hand: str, cage: str) -> tuple[np.ndarray, np.ndarray, dict, str]:
    name, make, point, normal, axis = SCENES[cage]
    parts = make()
    grasp = synthesize_hand_grasp(parts, hand, np.array(point), np.array(normal),
                                  np.array(axis), cage, METRES_PER_UNIT, line_centre=np.zeros(3),
                                  finger_length=FINGER_LENGTH, finger_collisions=True,
                                  max_opening_deg=HandOptions().max_opening_deg)  # params.yaml's default
    yaw, pitch = CAMERAS[cage]
    closed = dict(zip(grasp["joint_names"], grasp["joint_angles"]))
    return (picture(parts, grasp, before_closing(grasp), METRES_PER_UNIT, yaw, pitch),
            picture(parts, grasp, closed, METRES_PER_UNIT, yaw, pitch), grasp, name)


def render_grasp_folder(folder: Path, out: Path, title: str = "") -> None:
    """Before and after closing of a pipeline grasp (a synthesize artefact folder)."""
    import json

    from geocage.mesh.parts import load_parts

    meta = json.loads((folder / "meta.json").read_text())
    grasp = json.loads((folder / "grasp.json").read_text())
    store = folder.parent.parent
    parts = load_parts(store / "decompose" / meta["inputs"]["parts"] / "parts.npz")
    label = meta["label"]
    render_grasp(parts, grasp, out, title or f"{label['hand']} {label['cage']} on {label['object']}, "
                 f"sample {label['sample']}, scale {label['scale']:g}")


NET_COLOUR = (0.25, 0.35, 0.85, 1.0)


def _net_box(grasp: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A net's sphere centres (k, 3) and radii (k,) in metres, and the box around them."""
    mpu = grasp["metres_per_unit"]
    centres = np.asarray(grasp["spheres"]["centres"], dtype=np.float64).reshape(-1, 3) * mpu
    radii = np.asarray(grasp["spheres"]["radii"], dtype=np.float64) * mpu
    if not len(centres):
        return centres, radii, np.zeros(3), np.zeros(3)
    return centres, radii, (centres - radii.max()).min(axis=0), (centres + radii.max()).max(axis=0)


def object_box(parts, metres_per_unit: float) -> tuple[np.ndarray, np.ndarray]:
    """The box (low, high), metres, around the object's parts."""
    return (np.min([v.min(axis=0) for v, _ in parts], axis=0) * metres_per_unit,
            np.max([v.max(axis=0) for v, _ in parts], axis=0) * metres_per_unit)


def orbit(client: int, low, high, yaw: float, pitch: float) -> np.ndarray:
    """Render with the orbit camera far enough out to show the whole box ``low``, ``high``."""
    size = float(np.linalg.norm(np.asarray(high) - np.asarray(low)))
    return render(client, 0.5 * (np.asarray(low) + np.asarray(high)), distance=1.1 * size + 0.05, yaw=yaw, pitch=pitch)


def close_up(parts, metres_per_unit: float, low, high) -> bool:
    """Whether the object is so much larger than the hand in box ``low``, ``high`` that a
    picture frames the hand (:func:`framed`)."""
    object_low, object_high = object_box(parts, metres_per_unit)
    hand_size = float(np.linalg.norm(np.asarray(high) - np.asarray(low)))
    return float(np.linalg.norm(object_high - object_low)) > CLOSE_UP_RATIO * hand_size


def net_picture(parts, grasp: dict, yaw: float, pitch: float, whole: bool) -> np.ndarray:
    """The object and a net of points (synthesize's spheres) as placed: all of it from an
    orbit camera (``whole``), else as :func:`framed` shows a hand (close up from outside
    when the object is far larger than the net)."""
    mpu = grasp["metres_per_unit"]
    centres, radii, low, high = _net_box(grasp)
    with physics.simulation(gravity=0.0) as client:
        add_visual_mesh(client, parts, mpu, OBJECT_COLOUR)
        for radius in np.unique(radii):  # one visual shape per radius, its spheres as one batch
            shape = p.createVisualShape(p.GEOM_SPHERE, radius=float(radius), rgbaColor=list(NET_COLOUR),
                                        physicsClientId=client)
            p.createMultiBody(0.0, -1, shape, batchPositions=centres[radii == radius].tolist(),
                              physicsClientId=client)
        if whole or not len(centres):
            object_low, object_high = object_box(parts, mpu)
            if len(centres):
                object_low, object_high = np.minimum(object_low, low), np.maximum(object_high, high)
            return orbit(client, object_low, object_high, yaw, pitch)
        approach = -np.asarray(grasp.get("normal", [0.0, 0.0, -1.0]), dtype=float)  # the net faces the surface
        return framed(client, parts, mpu, low, high, approach, yaw, pitch)


def grasp_folder_of_row(row: str, results: Path, store: Path) -> Path:
    """The synthesize artefact folder of one row of a run's results.csv, named as
    ``OBJECT,SCALE,SAMPLE,HAND,CAGE`` (e.g. ``cup,4,1,net,S2``): its verify task's grasp input."""
    import json

    import pandas as pd

    fields = row.split(",")
    if len(fields) != 5:
        raise SystemExit(f"--row {row!r}: expected OBJECT,SCALE,SAMPLE,HAND,CAGE, e.g. cup,4,1,net,S2")
    obj, scale, sample, hand, cage = fields
    if not results.is_file():
        raise SystemExit(f"{results}: no such file (run `python pipeline.py` first, or give --results)")
    table = pd.read_csv(results)
    match = table[(table.object == obj) & (table.scale == float(scale)) & (table["sample"] == int(sample))
                  & (table.hand == hand) & (table.cage == cage)]
    if match.empty:
        raise SystemExit(f"--row {row!r}: no such row in {results}")
    meta = store / "verify" / str(match.iloc[0].verify_key) / "meta.json"
    if not meta.is_file():
        raise SystemExit(f"{meta}: not in the store (rerun `python pipeline.py` to make it)")
    folder = store / "synthesize" / json.loads(meta.read_text())["inputs"]["grasp"]
    if not (folder / "grasp.json").is_file():
        raise SystemExit(f"{folder}: the grasp is not in the store (rerun `python pipeline.py` to make it)")
    return folder


def render_grasp(parts, grasp: dict, out: Path, title: str, spec=None) -> None:
    """One PNG of a grasp (what synthesize returned): an articulated hand after the approach
    and closed; a net of points from two sides (it has no closing)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(10.4, 4.3))
    if grasp["hand"] == "net":
        count = len(grasp["spheres"]["centres"])
        _, _, low, high = _net_box(grasp)
        second = "close up" if count and close_up(parts, grasp["metres_per_unit"], low, high) else "from the other side"
        for ax, (label, yaw, whole) in zip(axes, ((f"net of {count} spheres", 35.0, True), (second, 215.0, False))):
            ax.imshow(net_picture(parts, grasp, yaw, -20.0, whole))
            ax.set_title(label, fontsize=9)
            ax.axis("off")
    else:
        closed = dict(zip(grasp["joint_names"], grasp["joint_angles"]))
        for ax, (label, angles) in zip(axes, (("after the approach", before_closing(grasp)), ("closed", closed))):
            ax.imshow(picture(parts, grasp, angles, grasp["metres_per_unit"], 35.0, -20.0, spec=spec))
            ax.set_title(label, fontsize=9)
            ax.axis("off")
    figure.suptitle(title, fontsize=10)
    figure.tight_layout()
    figure.savefig(out, dpi=100, metadata={"Software": None})
    plt.close(figure)


def main(argv=None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("hands", nargs="*", default=list(HAND_NAMES))
    parser.add_argument("--out", default=str(ROOT / "reports/figures"))
    parser.add_argument("--grasp", type=Path, help="render this synthesize artefact folder to --out (a .png)")
    parser.add_argument("--row", help="render the grasp of this row of --results to --out: "
                                      "OBJECT,SCALE,SAMPLE,HAND,CAGE, e.g. cup,4,1,net,S2")
    parser.add_argument("--results", type=Path, default=ROOT / "reports" / "results.csv")
    parser.add_argument("--store", type=Path, default=ROOT / "data" / "derived")
    parser.add_argument("--title", default="")
    args = parser.parse_args(argv)
    if args.row:
        args.grasp = grasp_folder_of_row(args.row, args.results, args.store)
    if args.grasp:
        render_grasp_folder(args.grasp, Path(args.out), args.title)
        print(f"wrote {args.out}")
        return
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for hand in args.hands:
        spec = load_hand(hand)
        cages = [cage for cage in ("S2", "S1") if cage in spec.cages]
        figure, axes = plt.subplots(len(cages), 2, figsize=(10.4, 4.3 * len(cages)), squeeze=False)
        for row, cage in zip(axes, cages):
            before, after, grasp, name = hand_pictures(hand, cage)
            touching = sum(s["touching"] for s in grasp["fingers"].values())
            row[0].imshow(before)
            row[0].set_title(f"{cage} on the {name} (scale 1), after the approach", fontsize=9)
            row[1].imshow(after)
            row[1].set_title(f"closed: {touching}/{len(grasp['fingers'])} fingers touching", fontsize=9)
            for ax in row:
                ax.axis("off")
        figure.suptitle(f"{hand}: {len(spec.fingers)} fingers, {spec.dof} DOF, "
                        f"F_l = {FINGER_LENGTH} m", fontsize=11)
        figure.tight_layout()
        path = out / f"hand_{hand}.png"
        figure.savefig(path, dpi=100, metadata={"Software": None})
        plt.close(figure)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
