"""The hand's way to its grasp, for the recordings: every pose the approach and the
autoclose of :mod:`geocage.closing` put the hand in.

``with tracing.trace() as trace:`` around :func:`geocage.grasping.synthesize_hand_grasp`
collects, each time closing moves the hand's base or sets its joints, the world pose of
every link frame (forward kinematics of the state just set; read-only, the closing's
own queries see the same world). ``trace.states(limit)`` thins them to at most
``limit`` states, always keeping the first and last of each phase.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

_ACTIVE: list["Trace"] = []  # the traces being collected (closing calls notify / phase)


@dataclass
class Trace:
    phases: list[str] = field(default_factory=list)  # per state: "approach" or "autoclose"
    poses: list[np.ndarray] = field(default_factory=list)  # per state: (L, 7) link frames, base first
    phase: str = "placement"
    _base_from_com: dict = field(default_factory=dict)

    def record(self, client: int, body: int) -> None:
        if body not in self._base_from_com:
            inertial = p.getDynamicsInfo(body, -1, physicsClientId=client)[3:5]
            self._base_from_com[body] = p.invertTransform(*inertial)
        com_position, com_orientation = p.getBasePositionAndOrientation(body, physicsClientId=client)
        base = p.multiplyTransforms(com_position, com_orientation, *self._base_from_com[body])
        rows = [(*base[0], *base[1])]
        links = list(range(p.getNumJoints(body, physicsClientId=client)))
        if links:
            for state in p.getLinkStates(body, links, computeForwardKinematics=True, physicsClientId=client):
                rows.append((*state[4], *state[5]))
        self.phases.append(self.phase)
        self.poses.append(np.asarray(rows, dtype=np.float64))

    def states(self, limit: int = 60) -> tuple[list[str], np.ndarray]:
        """(phases, poses (S, L, 7)) of at most ``limit`` states, evenly spaced within each
        phase, the first and the last state of every phase kept."""
        if not self.poses:
            return [], np.zeros((0, 0, 7))
        keep = set()
        bounds = [0] + [i for i in range(1, len(self.phases)) if self.phases[i] != self.phases[i - 1]] \
            + [len(self.phases)]
        share = max(2, limit // max(1, len(bounds) - 1))
        for start, stop in zip(bounds[:-1], bounds[1:]):
            keep.update(np.unique(np.linspace(start, stop - 1, min(share, stop - start)).round().astype(int)).tolist())
        order = sorted(keep)
        return [self.phases[i] for i in order], np.stack([self.poses[i] for i in order])


def notify(client: int, body: int) -> None:
    """Called by geocage.closing after it moved the hand or set its joints."""
    for active in _ACTIVE:
        active.record(client, body)


def set_phase(name: str) -> None:
    for active in _ACTIVE:
        active.phase = name


@contextlib.contextmanager
def trace():
    """Collect the hand's states while the block runs (nested traces each get them all)."""
    current = Trace()
    _ACTIVE.append(current)
    try:
        yield current
    finally:
        _ACTIVE.remove(current)
