"""The hand's way to its grasp, for the recordings: every pose the approach and the
autoclose of :mod:`geocage.grasp.closing` put the hand in.

``with tracing.trace() as trace:`` around :func:`geocage.grasp.synthesis.synthesize_hand_grasp`
collects, each time closing moves the hand's base or sets its joints, the world pose of
every link frame (forward kinematics of the state just set; read-only, the closing's
own queries see the same world). ``trace.states(limit)`` thins them to at most
``limit`` states, always keeping the first and last of each phase. :func:`link_frames`
(the pose of every link frame) is what :class:`geocage.sim.hand.HandSampler` samples too.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

_ACTIVE: list["Trace"] = []  # the traces being collected (closing calls notify / phase)


def link_frames(client: int, body: int, *, forward_kinematics: bool = False) -> np.ndarray:
    """World pose (position, xyzw) of every URDF link frame of ``body``, the base first,
    (L, 7). The base's pose comes from its inertial frame (what PyBullet reports) and
    the inertial frame's offset in the link. ``forward_kinematics``: recompute the links
    from joints just reset (not needed right after a simulation step)."""
    inertial = p.getDynamicsInfo(body, -1, physicsClientId=client)[3:5]  # base COM in the base link frame
    com_position, com_orientation = p.getBasePositionAndOrientation(body, physicsClientId=client)
    base = p.multiplyTransforms(com_position, com_orientation, *p.invertTransform(*inertial))
    rows = [(*base[0], *base[1])]
    links = list(range(p.getNumJoints(body, physicsClientId=client)))
    if links:
        for state in p.getLinkStates(body, links, computeForwardKinematics=forward_kinematics,
                                     physicsClientId=client):
            rows.append((*state[4], *state[5]))
    return np.asarray(rows, dtype=np.float64)


@dataclass
class Trace:
    phases: list[str] = field(default_factory=list)  # per state: "approach" or "autoclose"
    poses: list[np.ndarray] = field(default_factory=list)  # per state: (L, 7) link frames, base first
    phase: str = "placement"

    def record(self, client: int, body: int) -> None:
        self.phases.append(self.phase)
        self.poses.append(link_frames(client, body, forward_kinematics=True))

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
    """Called by geocage.grasp.closing after it moved the hand or set its joints."""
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
