"""Names in the recordings, one rule for every stage and report.

* Application id: ``geocage``. Recording id: the object's name (``cup``), for each task's
  ``recording.rrd`` and for the merged ``reports/recordings/<object>.rrd`` alike, so an
  object's recordings open as one recording whether they were merged or not. The
  run's tables and plots are the object ``aggregate``.
* Entity path of a task: ``<stage>/k<sample, 2 digits>/s<scale>/<hand>/<cage>``, each
  part present when the task has that label: ``verify/k03/s4/schunk_sdh/S2``; a shake
  test's replicate r > 1 adds ``/r<r>``.
"""

from __future__ import annotations


def recording_id(label: dict, stage: str) -> str:
    """The recording id of a task: its object, or the stage for tasks without one."""
    return str(label.get("object", stage))


def entity_path(stage: str, label: dict) -> str:
    """Entity path of a task in its object's recording: ``stage/k03/s4/hand/cage``."""
    parts = [stage]
    if "sample" in label:
        parts.append(f"k{label['sample']:02d}")
    if "scale" in label:
        parts.append(f"s{label['scale']:g}")
    parts += [str(label[k]) for k in ("hand", "cage") if k in label]
    if "replicate" in label:  # a shake test's replicate r > 1 (verify.replicates)
        parts.append(f"r{label['replicate']}")
    return "/".join(parts)
