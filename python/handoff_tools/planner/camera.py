"""The head camera's geometry: where it sits on the G1, its intrinsics, and adding it to a scene.

A ZED-M-like RGB-D camera fixed to `torso_link` (the paper's head-mounted ZED-M; the G1's
head is part of the torso body, so the camera moves with the waist joints, not the pelvis).
ZED-M public spec: 90 deg (H) x 60 deg (V) field of view, depth 0.1-15 m. With square
pixels, fovy 60 deg and an image W/H = tan(45)/tan(30) = 1.732 give both angles; the
default 320 x 185 is that at a size the CPU renders quickly (H-FoV 89.9 deg).

Placement (an assumption: the paper gives no mount pose): 0.075 m ahead of the head
sphere's centre (torso frame (0, 0, 0.43), radius 0.06), pitched 35 deg down so a table
top 0.3-1.5 m ahead and the floor from ~0.6 m are in view with the robot standing.

MuJoCo cameras look along their frame's -z with +y up; pixel (u, v) (column, row from the
top-left) has its centre at (u + 0.5, v + 0.5), fx = fy = (H/2) / tan(fovy/2), cx = W/2, cy = H/2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from handoff_tools.planner.errors import PlannerConfigError

HEAD_CAMERA = "head_camera"


@dataclass(frozen=True)
class HeadCameraConfig:
    name: str = HEAD_CAMERA
    body: str = "torso_link"
    pos: tuple[float, float, float] = (0.075, 0.0, 0.43)   # in the torso_link frame, m
    pitch_deg: float = 35.0                                 # down from the torso's forward axis
    width: int = 320
    height: int = 185
    fovy_deg: float = 60.0
    min_depth_m: float = 0.1                                # ZED-M range; outside it depth is invalid
    max_depth_m: float = 15.0

    def __post_init__(self) -> None:
        if not (8 <= self.width <= 4096 and 8 <= self.height <= 4096):
            raise PlannerConfigError(f"camera: image size {self.width}x{self.height} out of 8..4096")
        if not 1.0 <= self.fovy_deg <= 170.0:
            raise PlannerConfigError(f"camera: fovy_deg {self.fovy_deg} out of 1..170")
        if not 0.0 < self.min_depth_m < self.max_depth_m:
            raise PlannerConfigError("camera: need 0 < min_depth_m < max_depth_m")

    def quat(self) -> np.ndarray:
        """Orientation in the body frame (w, x, y, z): camera -z = forward pitched down, +x = body -y."""
        pitch = math.radians(self.pitch_deg)
        forward = np.array([math.cos(pitch), 0.0, -math.sin(pitch)])
        x_axis = np.array([0.0, -1.0, 0.0])
        z_axis = -forward
        y_axis = np.cross(z_axis, x_axis)
        rotation = np.column_stack([x_axis, y_axis, z_axis])
        return _quat_from_matrix(rotation)


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_config(cls, config: HeadCameraConfig) -> "Intrinsics":
        f = (config.height / 2.0) / math.tan(math.radians(config.fovy_deg) / 2.0)
        return cls(config.width, config.height, f, f, config.width / 2.0, config.height / 2.0)

    @property
    def horizontal_fov_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.cx / self.fx))

    def rays(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Camera-frame points at unit depth (distance 1 along -z) for pixels (u, v): [..., 3]."""
        x = (np.asarray(u, float) + 0.5 - self.cx) / self.fx
        y = -(np.asarray(v, float) + 0.5 - self.cy) / self.fy
        return np.stack([x, y, -np.ones_like(x)], axis=-1)


def add_head_camera(spec, config: HeadCameraConfig = HeadCameraConfig()):
    """Add the head camera to a MuJoCo `MjSpec` (the G1 scene's); returns the camera spec."""
    body = spec.body(config.body)
    if body is None:
        raise PlannerConfigError(f"camera: body '{config.body}' is not in the scene")
    if spec.camera(config.name) is not None:
        raise PlannerConfigError(f"camera: the scene already has a camera named '{config.name}'")
    offscreen = spec.visual.global_
    offscreen.offwidth = max(offscreen.offwidth, config.width)
    offscreen.offheight = max(offscreen.offheight, config.height)
    return body.add_camera(name=config.name, pos=list(config.pos), quat=config.quat().tolist(),
                           fovy=config.fovy_deg, resolution=[config.width, config.height])


def _quat_from_matrix(rotation: np.ndarray) -> np.ndarray:
    import mujoco

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=float).reshape(9))
    return quat
