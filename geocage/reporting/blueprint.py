"""The layout a merged recording opens with, and pictures of it taken by Rerun's own viewer.

* :func:`object_blueprint` is the layout of ``reports/recordings/<object>.rrd``: three tabs,

  1. ``mesh stages``: load, noise, reconstruct, remesh and scores of one sample, a grid of
     views each looking at the whole object (bounding radius 1, object units) from the same
     eye, the object's up axis up, and the scores' colour legend beside them;
  2. ``placement``: where synthesize put one grasp's hand (closed by autoclose at the end of
     the ``synth_step`` timeline) on the original, the chosen ball and, for S1, its path;
  3. ``grasp``: that grasp's shake test (metres, Z up, the ``sim_step`` timeline) above its
     hand-object distance, contact and joint-angle plots and its verdict.

  It is attached to a merged recording at publish time (workflow/publish.py), so that a
  change of the layout changes no stage's key; :func:`attach_blueprint` does it in place.
* :func:`screenshot` writes what the viewer shows for a recording and a blueprint (a tab, a
  timeline, paused at its start or following to its end) as a PNG: ``rerun --screenshot-to``
  under ``xvfb-run`` with Mesa's software Vulkan driver. The recording is never edited: the
  blueprint is a separate ``.rbl`` file given beside it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from geocage.reporting.viewer import SIM_TIMELINE, SYNTH_TIMELINE

TABS = ("mesh stages", "placement", "grasp")
UP_AXES = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0), "+z": (0, 0, 1), "-z": (0, 0, -1)}
EYE_DISTANCE = 2.8  # object units from the centre: a bounding radius of 1 fills most of a view
SCREENSHOT_TIMEOUT_S = 180


def eye(up: str = "+z"):
    """The 3-D views' eye: from the front and a little above, at EYE_DISTANCE from the origin,
    ``up`` (an ObjectSpec's up axis) up."""
    import rerun.blueprint as rrb

    up_vector = np.asarray(UP_AXES[up], dtype=np.float64)
    front = np.roll(up_vector, 1)  # an axis orthogonal to up
    side = np.cross(up_vector, front)
    position = EYE_DISTANCE * (0.75 * front + 0.45 * side + 0.45 * up_vector) / np.linalg.norm([0.75, 0.45, 0.45])
    return rrb.EyeControls3D(position=position.tolist(), look_target=[0.0, 0.0, 0.0], eye_up=up_vector.tolist())


def placement_eye(grasp: dict, up: str = "+z"):
    """The placement view's eye controls: the eye of :func:`placement_position`, looking at
    the grasp's point, ``up`` up."""
    import rerun.blueprint as rrb

    position = placement_position(grasp, up)
    return rrb.EyeControls3D(position=position.tolist(), look_target=list(map(float, grasp["point"])),
                             eye_up=list(UP_AXES[up]))


def placement_position(grasp: dict, up: str = "+z") -> np.ndarray:
    """Where an eye sees the hand of a placement (a synthesize task's grasp.json) beside the
    object rather than its back: for S1 along the cage's axis (the fingers close round it),
    for S2 from the side of the ball's normal, a little above; far enough for the hand's
    fingers (``finger_length``, in object units by ``metres_per_unit``). Of the two sides
    along that direction, not one from below (when the other is not), the one where fewer of
    the original's vertices
    (``original_vertices``, (k, 3), if the record has them: :func:`geocage.workflow.view.grasp_record`)
    stand between the eye and the ball; on a tie, the first. Returns (3,) float64, object units."""
    up_vector = np.asarray(UP_AXES[up], dtype=np.float64)
    point, normal = np.asarray(grasp["point"], dtype=np.float64), np.asarray(grasp["normal"], dtype=np.float64)
    if grasp.get("cage") == "S1" and "axis" in grasp:
        direction = np.asarray(grasp["axis"], dtype=np.float64)
    else:
        direction = np.cross(normal, up_vector)
        if np.linalg.norm(direction) < 1e-6:  # the normal along up: any side
            direction = np.cross(normal, np.roll(up_vector, 1))
    reach = float(grasp.get("finger_length", 0.155)) / float(grasp.get("metres_per_unit", 1.0))
    distance = 1.0 + 1.8 * reach
    sides = []
    for sign in (1.0, -1.0):
        side = sign * direction / np.linalg.norm(direction) + 0.35 * up_vector
        sides.append(side / np.linalg.norm(side))
    above = [side for side in sides if side @ up_vector > -0.1]  # not from under the object (a table's view)
    sides = above or sides
    if grasp.get("original_vertices") is not None and len(sides) == 2:
        blocking = [occluders(np.asarray(grasp["original_vertices"], dtype=np.float64), point, side, distance)
                    for side in sides]
        sides = [sides[int(blocking[1] < blocking[0])]]
    return point + distance * sides[0]


def occluders(vertices: np.ndarray, point: np.ndarray, direction: np.ndarray, distance: float,
              near: float = 0.05, spread: float = 0.25) -> int:
    """How many of ``vertices`` (k, 3) lie in the cone from ``point`` (3,) towards an eye at
    ``point + distance * direction`` (unit (3,)): farther than ``near`` from the point along
    the line, nearer than the eye, and within ``spread`` times that depth of the line (with
    ``near`` added, the ball's own neighbourhood). Object units."""
    offset = vertices - point
    depth = offset @ direction
    lateral = np.linalg.norm(offset - depth[:, None] * direction, axis=1)
    return int(((depth > near) & (depth < distance) & (lateral < near + spread * depth)).sum())


def default_grasp(entities: list[str]) -> str | None:
    """The grasp the layout shows: the first articulated hand's (sorted), else the first net's."""
    verifies = sorted(e for e in entities if e.startswith("verify/"))
    articulated = [e for e in verifies if "/net/" not in e]
    return (articulated or verifies or [None])[0]


def _mesh_stages_tab(entities: list[str], sample: int, up: str):
    import rerun.blueprint as rrb

    k = f"k{sample:02d}"
    stages = [("load", "load"), ("noise", f"noise/{k}"), ("reconstruct", f"reconstruct/{k}"),
              ("remesh", f"remesh/{k}")]
    scores = sorted(e for e in entities if e.startswith(f"scores/{k}/"))
    if scores:
        stages.append(("scores: S, best balls", scores[0]))
    views = [rrb.Spatial3DView(origin=f"/{entity}", name=name, eye_controls=eye(up))
             for name, entity in stages if entity == "load" or entity in entities]
    if scores:
        views.append(rrb.TextDocumentView(origin=f"/{scores[0]}/legend", name="scores: colour legend"))
    if not views:
        return None
    return rrb.Grid(*views, grid_columns=3, name=f"mesh stages, sample {sample}")


def _placement_tab(entities: list[str], grasp: str, up: str, eye_controls=None):
    import rerun.blueprint as rrb

    placement = "synthesize/" + grasp.split("/", 1)[1]
    if placement not in entities:
        return None
    contents = ["/load/original/**", f"/{placement}/**"]
    _, sample, scale, _, cage = grasp.split("/")
    if cage == "S1" and f"scores/{sample}/{scale}" in entities:  # the ball's winding path, blue
        contents.append(f"/scores/{sample}/{scale}/best_S1/path")
    # without the grasp's eye (placement_eye) the viewer frames what the view holds
    return rrb.Spatial3DView(origin="/", contents=contents, name=f"placement {placement} (object units)",
                             eye_controls=eye_controls or rrb.EyeControls3D(eye_up=list(UP_AXES[up])))


def _grasp_tab(grasp: str):
    import rerun.blueprint as rrb

    plots = [rrb.TimeSeriesView(origin=f"/{grasp}/plots/distance", name="hand-object distance, m"),
             rrb.TimeSeriesView(origin=f"/{grasp}/plots/contact", name="contact (1 = touching)"),
             rrb.TimeSeriesView(origin=f"/{grasp}/plots/joints", name="joint angles, rad (one line per joint)",
                                plot_legend=rrb.PlotLegend(visible=False)),
             rrb.TextDocumentView(origin=f"/{grasp}/result", name="verdict")]
    return rrb.Vertical(rrb.Spatial3DView(origin=f"/{grasp}", name=f"{grasp} (metres, Z up)"),
                        rrb.Horizontal(*plots, column_shares=[2, 1, 2, 1]), row_shares=[3, 1],
                        name=f"grasp {grasp}")


def object_blueprint(entities: list[str], *, sample: int = 1, grasp: str | None = None, up: str = "+z",
                     tab: str | None = None, play: str | None = None, panels: bool = True,
                     grasp_record: dict | None = None):
    """The layout of one object's merged recording (see the module docstring).

    entities : the task entity paths in it (``noise/k01``, ``verify/k01/s4/schunk_sdh/S2``, ...).
    sample : whose mesh stages the first tab shows. grasp : the verify entity of the other
    two (default :func:`default_grasp`). up : the object's up axis. tab : the tab it opens
    on, one of TABS (default the first). play : None (the viewer's default), ``"start"``
    (paused at the start of the tab's timeline) or ``"end"`` (following to its end: the hand
    after autoclose, the last simulated step). panels : False collapses the side panels.
    grasp_record : the grasp's grasp.json (synthesize), for the placement tab's eye
    (:func:`placement_eye`); without it the viewer frames the view itself.
    """
    import rerun.blueprint as rrb

    grasp = grasp if grasp is not None else default_grasp(entities)
    tabs = {"mesh stages": _mesh_stages_tab(entities, sample, up)}
    if grasp is not None:
        eye_controls = placement_eye(grasp_record, up) if grasp_record else None
        tabs["placement"], tabs["grasp"] = _placement_tab(entities, grasp, up, eye_controls), _grasp_tab(grasp)
    tabs = {name: view for name, view in tabs.items() if view is not None}
    if tab is not None and tab not in tabs:
        raise ValueError(f"tab {tab!r}: this recording's layout has {', '.join(tabs) or 'no tab'}")
    parts = [rrb.Tabs(*tabs.values(), active_tab=list(tabs).index(tab) if tab else 0)]
    if play is not None:
        if play not in ("start", "end"):
            raise ValueError(f"play must be None, 'start' or 'end', got {play!r}")
        timeline = SYNTH_TIMELINE if tab == "placement" else SIM_TIMELINE
        parts.append(rrb.TimePanel(timeline=timeline, play_state="paused" if play == "start" else "following",
                                   state=None if panels else "collapsed"))
    return rrb.Blueprint(*parts, collapse_panels=not panels)


def attach_blueprint(rrd, blueprint, application_id: str) -> None:
    """Add ``blueprint`` (activated, the default) to the merged recording ``rrd`` in place.

    A separate pass of ``rerun rrd route`` without a recording id, because the pass that
    merges the task recordings under one id drops blueprint activations."""
    from geocage.reporting.recording import MERGE_TIMEOUT_S, rerun_cli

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


def viewer_command(rrd: Path, layout: Path | None = None) -> list[str]:
    """The command that opens ``rrd`` (with the blueprint file ``layout``) in the viewer."""
    from geocage.reporting.recording import rerun_cli

    return [rerun_cli(), str(rrd), *([str(layout)] if layout else [])]


def shown_prefixes(sample: int, grasp: str | None) -> tuple[str, ...]:
    """The entity paths the layout's tabs show for ``sample`` and the verify entity ``grasp``."""
    k = f"k{sample:02d}"
    prefixes = ["/load", f"/noise/{k}", f"/reconstruct/{k}", f"/remesh/{k}", f"/scores/{k}"]
    if grasp:
        _, sample_part, scale, *_ = grasp.split("/")
        tail = grasp.split("/", 1)[1]
        prefixes += [f"/synthesize/{tail}", f"/verify/{tail}", f"/scores/{sample_part}/{scale}"]
    return tuple(prefixes)


def _only(rrd: Path, prefixes: tuple[str, ...], folder: Path) -> Path:
    """A copy of ``rrd`` holding only the entities under ``prefixes`` (``rerun rrd filter``,
    which copies chunks as they are)."""
    from geocage.reporting.recording import MERGE_TIMEOUT_S, recording_entities, rerun_cli

    drop = [e for e in recording_entities(rrd)
            if e != "/" and not any(e == p or e.startswith(p + "/") or p.startswith(e + "/") for p in prefixes)]
    out = folder / rrd.name
    done = subprocess.run([rerun_cli(), "rrd", "filter", "-o", str(out), str(rrd),
                           *[arg for entity in drop for arg in ("--drop-entity", entity)]],
                          capture_output=True, text=True, timeout=MERGE_TIMEOUT_S)
    if done.returncode != 0:
        raise RuntimeError(f"filtering {rrd} failed: {done.stderr.strip()[-400:]}")
    return out


def screenshot(rrd: Path, png: Path, blueprint, application_id: str, *, size: tuple[int, int] = (1500, 950),
               only: tuple[str, ...] | None = None) -> Path:
    """What Rerun's viewer shows for ``rrd`` under ``blueprint``, as ``png`` (twice ``size``
    in pixels: the viewer draws at two pixels per point). ``only`` (entity path prefixes, e.g.
    :func:`shown_prefixes`): open a copy holding just those entities, because the viewer takes
    its picture before a large file (a full run's 100 MB) has streamed in, and would show a
    hand whose chunks had not arrived yet as no hand. Raises RuntimeError naming what to
    install when xvfb-run, xauth or the software Vulkan driver are missing."""
    from geocage import viewer_sysdeps

    missing = viewer_sysdeps.missing_viewer()
    if missing:
        raise RuntimeError(f"a screenshot needs {', '.join(missing)} (Debian/Ubuntu: sudo apt-get install "
                           f"{' '.join(sorted(set(missing.values())))}); run make as root to install them")
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    width, height = size
    with tempfile.TemporaryDirectory() as tmp:
        layout = Path(tmp) / "layout.rbl"
        blueprint.save(application_id, str(layout))
        shot = Path(tmp) / "shot.png"
        rrd = _only(Path(rrd), only, Path(tmp)) if only else rrd
        # RUST_LOG=error: the viewer turns warnings (software rasteriser, a container) into notices
        # over the views; a virtual screen six times the window (which has two pixels per point)
        # puts the pointer, which starts at the screen's centre, outside it: no hover tooltip
        env = dict(os.environ, VK_ICD_FILENAMES=viewer_sysdeps.lavapipe_icd(), WGPU_BACKEND="vulkan", RUST_LOG="error")
        command = ["xvfb-run", "-a", "-s", f"-screen 0 {6 * width}x{6 * height}x24",
                   *viewer_command(rrd, layout)[:1], "--screenshot-to", str(shot), "--window-size",
                   f"{width}x{height}", *viewer_command(rrd, layout)[1:]]
        done = subprocess.run(command, capture_output=True, text=True, timeout=SCREENSHOT_TIMEOUT_S, env=env)
        if done.returncode != 0 or not shot.is_file():
            raise RuntimeError(f"the viewer made no screenshot of {rrd}: {(done.stderr or done.stdout).strip()[-400:]}")
        shutil.move(str(shot), str(png))
    return png
