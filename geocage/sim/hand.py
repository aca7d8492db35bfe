"""A hand in a PyBullet world, whatever the manipulator: turning what the shake test and the
certificate take as ``hand`` into a builder (:func:`as_hand_builder`), how far its links
reach from a centre (:func:`hand_reach`), and sampling its links' poses along a simulation
for the recordings (:class:`HandSampler`).
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from geocage.sim import physics, tracing
from geocage.sim.physics import HandBuilder


def hand_reach(client: int, body: int, centre: np.ndarray) -> float:
    """Bound (m) on the distance from ``centre`` of any point of the hand's collision
    geometry, in any configuration of its joints; ``inf`` if a joint is not revolute,
    continuous, prismatic (with finite limits) or fixed.

    The base is rigid with ``centre``; a link's frame origin lies on its joint's axis,
    at a fixed place in the parent's frame, so along a chain the bound is the distance
    from ``centre`` to the first joint plus the (constant) distances between successive
    joint origins plus the link's own radius about its origin, measured on its current
    bounding box (which holds its collision geometry and margin)."""
    centre = np.asarray(centre, dtype=np.float64)
    base_low, base_high = p.getAABB(body, -1, physicsClientId=client)
    reach = corner_distance(base_low, base_high, centre)
    origin_reach: dict[int, float] = {}
    origins: dict[int, np.ndarray] = {-1: centre}
    for link in range(p.getNumJoints(body, physicsClientId=client)):
        info = p.getJointInfo(body, link, physicsClientId=client)
        if info[2] not in (p.JOINT_REVOLUTE, p.JOINT_FIXED, p.JOINT_PRISMATIC):
            return float("inf")
        parent = info[16]
        origin = np.asarray(p.getLinkState(body, link, physicsClientId=client)[4])
        origins[link] = origin
        # a prismatic joint moves its link's origin along its axis within its limits
        travel = (float(np.linalg.norm(info[13])) * (info[9] - info[8]) if info[2] == p.JOINT_PRISMATIC
                  else 0.0)
        if not np.isfinite(travel):
            return float("inf")
        # links come after their parents in PyBullet's order
        origin_reach[link] = (origin_reach.get(parent, 0.0) + float(np.linalg.norm(origin - origins[parent]))
                              + travel)
        low, high = p.getAABB(body, link, physicsClientId=client)
        reach = max(reach, origin_reach[link] + corner_distance(low, high, origin))
    return float(reach)


def as_hand_builder(hand, mass_ratio: float) -> HandBuilder | None:
    """What :func:`geocage.sim.shake.verify_grasp` and :func:`geocage.sim.escape.certify_grasp`
    take as ``hand`` -> a HandBuilder: a builder as it is, a net of spheres ``(centres,
    radii)`` (object units) through :func:`geocage.sim.physics.sphere_net_hand` with
    ``mass_ratio``; None stays None."""
    if hand is None or callable(hand):
        return hand
    centres, radii = hand
    return physics.sphere_net_hand(centres, radii, mass_ratio=mass_ratio)


_SHAPES = {p.GEOM_BOX: "box", p.GEOM_CYLINDER: "cylinder", p.GEOM_SPHERE: "sphere", p.GEOM_CAPSULE: "capsule",
           p.GEOM_MESH: "mesh"}


class HandSampler:
    """What a viewer needs to draw the hand over time, every ``every``-th state: the world
    pose of every link's frame (the base first) and the joint angles. Read-only queries
    after a step (no collision query: they do not change the simulation, and cost little)."""

    def __init__(self, client: int, hand: int, every: int):
        self.client, self.hand, self.every = client, hand, max(1, int(every))
        self.links = list(range(p.getNumJoints(hand, physicsClientId=client)))
        info = [p.getJointInfo(hand, j, physicsClientId=client) for j in self.links]
        self.joints = [j for j, row in zip(self.links, info) if row[2] != p.JOINT_FIXED]
        self.link_names = ["base"] + [row[12].decode() for row in info]
        self.joint_names = [info[j][1].decode() for j in self.joints]
        self.link_shapes = self.shapes()  # now: the world is emptied before timeline() is read
        self.steps: list[int] = []
        self.poses: list[np.ndarray] = []
        self.angles: list[list[float]] = []

    def sample(self, state: int) -> None:
        client, hand = self.client, self.hand
        self.poses.append(tracing.link_frames(client, hand))
        self.angles.append([row[0] for row in p.getJointStates(hand, self.joints, physicsClientId=client)]
                           if self.joints else [])
        self.steps.append(state)

    def shapes(self) -> list[dict]:
        """Each visual shape of the hand in its link's frame: link (name), type, size
        (box: full extents; cylinder and capsule: length, radius; sphere: radius), position,
        quaternion (xyzw), rgba."""
        rows = []
        for row in p.getVisualShapeData(self.hand, physicsClientId=self.client):
            rows.append({"link": self.link_names[row[1] + 1], "type": _SHAPES.get(row[2], "unknown"),
                         "size": [float(x) for x in row[3]], "position": [float(x) for x in row[5]],
                         "quaternion": [float(x) for x in row[6]], "rgba": [float(x) for x in row[7]]})
            if row[2] == p.GEOM_MESH:  # a URDF hand's convex part: its triangles, in the shape's frame
                from geocage.hands.urdf import read_obj

                mesh = read_obj(row[4].decode(errors="replace"))
                if mesh is not None:
                    rows[-1]["vertices"] = mesh[0] * np.asarray(row[3], dtype=np.float64)
                    rows[-1]["faces"] = mesh[1]
        return rows

    def timeline(self) -> dict:
        poses = np.stack(self.poses) if self.poses else np.zeros((0, len(self.link_names), 7))
        return {"steps": np.asarray(self.steps, dtype=np.int64), "link_names": self.link_names,
                "link_position": poses[:, :, :3], "link_quaternion": poses[:, :, 3:],
                "joint_names": self.joint_names, "joint_angles": np.asarray(self.angles, dtype=np.float64),
                "shapes": self.link_shapes}


def corner_distance(low, high, point: np.ndarray) -> float:
    corners = np.array(np.meshgrid(*zip(low, high))).reshape(3, -1).T
    return float(np.linalg.norm(corners - point, axis=1).max())
