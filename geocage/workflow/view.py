"""``pipeline.py view OBJECT [--where ...]``: one result in Rerun's viewer, its layout on that grasp.

The merged recording ``REPORTS/recordings/<object>.rrd`` opens with a blueprint (a separate
``.rbl`` file given beside it; the recording is not edited) whose tabs show the grasp the
selection names: the first verify task of the object, in graph order, whose labels match
``--where`` (hand, cage, scale, sample, ...; by default the layout's own choice). Where no
display is available the command that opens it is printed instead.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import tempfile
from pathlib import Path

from geocage.reporting import blueprint, recording
from geocage.reporting.centres import task_entity
from geocage.workflow.graph import build_graph
from geocage.workflow.selection import parse_where, select


def grasp_record(source, store, entity: str, obj: str) -> dict | None:
    """The grasp.json of the synthesize task behind object ``obj``'s verify entity ``entity``
    (``verify/k01/s4/schunk_sdh/S2``: the same for every object, hence ``obj``), or None when
    it is not in the store, with the vertices of the object's original mesh as
    ``original_vertices`` ((k, 3) float64, where the store has it). ``source``: the task graph
    (a list of tasks) or a params file."""
    import json

    from geocage.workflow.cache import Store
    from geocage.workflow.params import load_params

    if not isinstance(source, list):
        source = build_graph(*load_params(Path(source)))
    store = store if isinstance(store, Store) else Store(Path(store))
    for task in source:
        if (task.stage == "verify" and task.label.get("object") == obj
                and task_entity(task.stage, task.label) == entity):
            synthesize = task.inputs["grasp"]
            path = store.path("synthesize", synthesize.key) / "grasp.json"
            if not path.is_file():
                return None
            record = json.loads(path.read_text())
            original = synthesize.inputs.get("original")
            mesh = store.path("load", original.key) / "mesh.ply" if original is not None else None
            if mesh is not None and mesh.is_file():  # for the placement eye's view past the object
                from geocage.mesh.io import read_ply

                record["original_vertices"] = read_ply(mesh)[0]
            return record
    return None


class ViewError(ValueError):
    """The object, the selection or the recording cannot be shown; the message says why."""


def grasp_layout(params, base: Path, reports: Path, obj: str, where: str | None = None, tab: str = "grasp",
                 store=None):
    """(the merged recording, its blueprint focused on the chosen grasp, that verify task).

    Raises ViewError for an object the experiment does not have, a selection no grasp of it
    matches (naming the values there are), or a recording not yet published."""
    objects = list(params.experiment.objects)
    if obj not in objects:
        raise ViewError(f"object {obj!r} is not in this experiment (objects: {', '.join(objects)})")
    tasks = build_graph(params, base)
    try:
        wanted = {**(parse_where(where) if where else {}), "object": {obj}}
        chosen = select(tasks, only="verify", where=wanted)
    except ValueError as exc:
        raise ViewError(str(exc)) from None
    if not chosen:
        raise ViewError(f"{obj} has no grasp in this experiment: nothing to focus on")
    rrd = Path(reports) / "recordings" / f"{obj}.rrd"
    if not rrd.is_file():
        raise ViewError(f"{rrd} does not exist: run the pipeline (without --no-recordings) first")
    entities = [task_entity(t.stage, t.label) for t in tasks if t.label.get("object") == obj]
    grasp = chosen[0] if where else None
    entity = task_entity("verify", grasp.label) if grasp else blueprint.default_grasp(entities)
    record = grasp_record(tasks, store, entity, obj) if store is not None and entity else None
    layout = blueprint.object_blueprint(entities, sample=grasp.label["sample"] if grasp else 1,
                                        up=params.objects[obj].up, tab=tab, grasp=entity, grasp_record=record)
    return rrd, layout, grasp


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def open_in_viewer(rrd: Path, layout, *, launch: bool) -> list[str]:
    """Write the blueprint next to the system's temporary files and, if ``launch``, start the
    viewer on it (not waiting); returns the command."""
    folder = Path(tempfile.gettempdir()) / "geocage-view"
    folder.mkdir(exist_ok=True)
    rbl = folder / f"{rrd.stem}.rbl"
    layout.save(recording.APPLICATION_ID, str(rbl))
    command = blueprint.viewer_command(rrd, rbl)
    if launch:
        subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return command


def quoted(command: list[str]) -> str:
    return shlex.join(command)
