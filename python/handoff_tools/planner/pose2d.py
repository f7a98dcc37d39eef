"""Planar poses: carrying a pelvis-frame waypoint along while the robot walks.

Perception measures a target in the pelvis frame at 0.1 Hz; the tracker runs at 50 Hz. If
`delta` is the pelvis's pose now in the pelvis frame of the sighting (odometry: the sim's
base pose, or the robot's state estimate), the target in today's frame is
`delta.inverse().apply(target)`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def wrap_angle(angle: float) -> float:
    """To (-pi, pi]."""
    wrapped = math.atan2(math.sin(angle), math.cos(angle))
    return math.pi if wrapped == -math.pi else wrapped


@dataclass(frozen=True)
class Pose2D:
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def apply(self, point) -> np.ndarray:
        """A point given in this pose's frame, in the parent frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        px, py = float(point[0]), float(point[1])
        return np.array([self.x + c * px - s * py, self.y + s * px + c * py])

    def compose(self, other: "Pose2D") -> "Pose2D":
        """`other` (given in this pose's frame) in the parent frame."""
        x, y = self.apply((other.x, other.y))
        return Pose2D(float(x), float(y), wrap_angle(self.yaw + other.yaw))

    def inverse(self) -> "Pose2D":
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2D(-(c * self.x + s * self.y), s * self.x - c * self.y, wrap_angle(-self.yaw))
