"""What the recordings show beyond the meshes: the hands, their motion and the plots
under them, and the layout a merged recording opens with.

* :func:`log_hand_links` draws a hand's links once (static, each shape in its link's
  frame, ``<base>/links/<link>/shape``) and :func:`send_link_poses` moves them: one
  ``Transform3D`` column per link on the ``sim_step`` timeline (world poses of the
  URDF link frames, in metres).
* :func:`send_scalars` puts joint angles, the hand-object distance and the contact flag
  on the same timeline (``<base>/plots/...``), so a time-series view shows them under
  the 3D view.
* :func:`object_blueprint` is the layout of ``reports/recordings/<object>.rrd``: a tab
  with the mesh stages of one sample side by side, each in its own space, and a tab with
  one grasp (3D, Z up, metres) over its distance, contact and joint-angle plots.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

SIM_TIMELINE = "sim_step"


def log_hand_links(rec: rr.RecordingStream, base: str, shapes: list[dict], *, static: bool = True) -> None:
    """Each link's visual shapes under ``<base>/links/<link>/shape`` (link frame, metres).

    shapes : dicts with link, type (box, cylinder, sphere, capsule), size, position,
    quaternion (xyzw) and rgba, as ``geocage.shake`` samples them from PyBullet."""
    by_link: dict[str, list[dict]] = {}
    for shape in shapes:
        by_link.setdefault(shape["link"], []).append(shape)
    for link, items in by_link.items():
        entity = f"{base}/links/{link}/shape"
        boxes = [s for s in items if s["type"] == "box"]
        cylinders = [s for s in items if s["type"] in ("cylinder", "capsule")]
        spheres = [s for s in items if s["type"] == "sphere"]
        colours = lambda group: [[int(255 * c) for c in s["rgba"][:3]] for s in group]  # noqa: E731
        if boxes:
            rec.log(entity, rr.Boxes3D(centers=[s["position"] for s in boxes],
                                       half_sizes=[[0.5 * x for x in s["size"][:3]] for s in boxes],
                                       quaternions=[rr.Quaternion(xyzw=s["quaternion"]) for s in boxes],
                                       colors=colours(boxes), fill_mode="solid"), static=static)
        if cylinders:
            rec.log(f"{entity}_round", rr.Cylinders3D(lengths=[s["size"][0] for s in cylinders],
                                                      radii=[s["size"][1] for s in cylinders],
                                                      centers=[s["position"] for s in cylinders],
                                                      quaternions=[rr.Quaternion(xyzw=s["quaternion"])
                                                                   for s in cylinders],
                                                      colors=colours(cylinders), fill_mode="solid"),
                    static=static)
        if spheres:
            rec.log(f"{entity}_sphere", rr.Ellipsoids3D(centers=[s["position"] for s in spheres],
                                                        half_sizes=[[s["size"][0]] * 3 for s in spheres],
                                                        colors=colours(spheres), fill_mode="solid"), static=static)


def send_link_poses(rec: rr.RecordingStream, base: str, steps: np.ndarray, link_names: list[str],
                    positions: np.ndarray, quaternions: np.ndarray) -> None:
    """World pose of each link (S, L, 3) / (S, L, 4 xyzw) at the states ``steps`` (S,)."""
    index = [rr.TimeColumn(SIM_TIMELINE, sequence=np.asarray(steps, dtype=np.int64))]
    for k, link in enumerate(link_names):
        rec.send_columns(f"{base}/links/{link}", indexes=index, columns=rr.Transform3D.columns(
            translation=np.ascontiguousarray(positions[:, k], dtype=np.float32),
            quaternion=np.ascontiguousarray(quaternions[:, k], dtype=np.float32)))


def log_hand_pose(rec: rr.RecordingStream, base: str, link_names: list[str], positions: np.ndarray,
                  quaternions: np.ndarray) -> None:
    """One static pose of every link (L, 3) / (L, 4): a hand shown as it was placed."""
    for k, link in enumerate(link_names):
        rec.log(f"{base}/links/{link}", rr.Transform3D(translation=positions[k],
                                                       quaternion=rr.Quaternion(xyzw=quaternions[k])), static=True)


def send_scalars(rec: rr.RecordingStream, entity: str, steps: np.ndarray, values: np.ndarray) -> None:
    """A scalar series (S,) at the states ``steps`` on the simulation timeline."""
    rec.send_columns(entity, indexes=[rr.TimeColumn(SIM_TIMELINE, sequence=np.asarray(steps, dtype=np.int64))],
                     columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)))


def object_blueprint(entities: list[str], *, sample: int = 1, grasp: str | None = None):
    """The layout of one object's merged recording.

    entities : the task entity paths in it (``noise/k01``, ``verify/k01/s4/schunk_sdh/S2``, ...).
    sample : whose mesh stages the first tab shows. grasp : the verify entity of the
    second tab (default: the first articulated-hand grasp, else the first grasp)."""
    import rerun.blueprint as rrb

    k = f"k{sample:02d}"
    stages = [("load", "original"), ("noise", f"noise/{k}"), ("reconstruct", f"reconstruct/{k}"),
              ("remesh", f"remesh/{k}")]
    scores = sorted(e for e in entities if e.startswith(f"scores/{k}/"))
    if scores:
        stages.append(("scores", scores[0]))
    mesh_views = [rrb.Spatial3DView(origin=f"/{entity}" if entity != "original" else "/load", name=name)
                  for name, entity in stages if entity == "original" or entity in entities]
    tabs = [rrb.Horizontal(*mesh_views, name=f"mesh stages, sample {sample}")] if mesh_views else []
    verifies = sorted(e for e in entities if e.startswith("verify/"))
    if grasp is None and verifies:
        articulated = [e for e in verifies if "/net/" not in e]
        grasp = (articulated or verifies)[0]
    if grasp is not None:
        placement = "synthesize/" + grasp.split("/", 1)[1]
        if placement in entities:  # where synthesize put the hand, on the original (both in object units)
            tabs.append(rrb.Spatial3DView(origin="/", contents=["/load/original/**", f"/{placement}/**"],
                                          name=f"placement {placement} (object units)"))
        tabs.append(rrb.Vertical(
            rrb.Spatial3DView(origin=f"/{grasp}", name=f"{grasp} (metres, Z up)"),
            rrb.Horizontal(rrb.TimeSeriesView(origin=f"/{grasp}/plots/distance", name="hand-object distance, m"),
                           rrb.TimeSeriesView(origin=f"/{grasp}/plots/contact", name="contact (1 = touching)"),
                           rrb.TimeSeriesView(origin=f"/{grasp}/plots/joints", name="joint angles, rad")),
            row_shares=[3, 1], name=f"grasp {grasp}"))
    return rrb.Blueprint(rrb.Tabs(*tabs), collapse_panels=False)


def closed_hand_links(grasp: dict) -> dict:
    """The closed articulated hand of a grasp artefact as :class:`geocage.shake.HandSampler`
    samples it (one state: link poses in metres, shapes, joint angles), from a private
    PyBullet world in which nothing is simulated."""
    from . import physics
    from .grasping import articulated_hand_builder
    from .shake import HandSampler

    builder = articulated_hand_builder(grasp)
    with physics.simulation(gravity=0.0) as client:
        body = builder(client, physics.HandContext(grasp["metres_per_unit"], 1.0, 1.0)).body_id
        sampler = HandSampler(client, body, body, every=1, distance_cap=0.0)
        sampler.sample(0)
        return sampler.timeline()


def attach_blueprint(rrd, blueprint, application_id: str) -> None:
    """Add ``blueprint`` (activated, the default) to the merged recording ``rrd`` in place.

    A separate pass of ``rerun rrd route`` without a recording id, because the pass that
    merges the task recordings under one id drops blueprint activations."""
    import os
    import subprocess
    import tempfile
    from pathlib import Path

    from .recording import MERGE_TIMEOUT_S, rerun_cli

    rrd = Path(rrd)
    with tempfile.TemporaryDirectory(dir=rrd.parent) as tmp:
        layout = Path(tmp) / "layout.rbl"
        blueprint.save(application_id, str(layout))
        out = Path(tmp) / rrd.name
        done = subprocess.run([rerun_cli(), "rrd", "route", "-o", str(out), str(rrd), str(layout)],
                              capture_output=True, text=True, timeout=MERGE_TIMEOUT_S)
        if done.returncode != 0:
            raise RuntimeError(f"adding the blueprint to {rrd} failed: {done.stderr.strip()[-400:]}")
        os.replace(out, rrd)
