"""The robot's link capsules for whole-arm perception: one capsule per link, joint origin to joint origin.

A link carried by joint j is the capsule from joint j's origin to each child
joint's origin (to the end-effector frame's origin for the last link), of a
radius the robot's size suggests (default 0.06 m, the LWR's links). Primitive
capsules keep a distance query to ~tens of µs (see the design); meshes are
not used in the loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from mpc_mass.model.capsules import CapsuleSet
from mpc_mass.model.robots import Robot


def offset_in_frame(placement: pin.SE3, point: npt.ArrayLike) -> np.ndarray:
    """Return the world point's offset (3,) from the frame's origin in that frame's axes (m), for placement oMf."""
    return placement.rotation.T @ (np.asarray(point, dtype=float) - placement.translation)


@dataclass(frozen=True)
class LinkSegment:
    """A capsule of the arm: carried by joint `joint` (its frame name), from its origin to `end` (frame id)."""

    joint: str
    start_frame: int
    end_frame: int
    radius: float


class LinkCapsules:
    """Capsules of a robot's links, placed in the world from Pinocchio frame placements."""

    def __init__(self, robot: Robot, radius: float = 0.06):
        model = robot.model
        segments = []
        for jid in range(1, model.njoints):
            start = model.getFrameId(model.names[jid])
            ends = [model.getFrameId(model.names[c]) for c in range(jid + 1, model.njoints) if model.parents[c] == jid]
            if model.frames[robot.ee_frame_id].parentJoint == jid:
                ends.append(robot.ee_frame_id)
            segments += [LinkSegment(model.names[jid], start, end, radius) for end in ends]
        self.robot = robot
        self.segments = tuple(segments)  # coincident joint origins give zero-length capsules: spheres
        self._names = tuple(s.joint for s in self.segments)
        self._regions = ("robot",) * len(self.segments)
        self._back = (None,) * len(self.segments)
        self._radius = np.array([s.radius for s in self.segments])

    def capsules(self, data: pin.Data) -> CapsuleSet:
        """Return the link capsules in world coordinates (m), named by their joint; needs frame placements."""
        p0 = np.array([data.oMf[s.start_frame].translation for s in self.segments])
        p1 = np.array([data.oMf[s.end_frame].translation for s in self.segments])
        return self.capsules_at(p0, p1)

    def capsules_at(self, p0: np.ndarray, p1: np.ndarray) -> CapsuleSet:
        """Return the link capsules of the segments' world start and end points p0, p1 (S, 3; m)."""
        return CapsuleSet(self._names, self._regions, p0, p1, self._radius, self._back)

    def frame_and_offset(self, data: pin.Data, link: str, point: np.ndarray) -> tuple[str, np.ndarray]:
        """Return the joint frame carrying capsule `link` and `point`'s offset in that frame's axes (m)."""
        return link, offset_in_frame(data.oMf[self.robot.model.getFrameId(link)], point)


__all__ = ["LinkCapsules", "LinkSegment", "offset_in_frame"]
