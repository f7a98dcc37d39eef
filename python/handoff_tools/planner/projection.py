"""Back-projection: detector pixels + the depth image -> pelvis-frame points (the waypoints).

A pixel (u, v) with depth d (along the optical axis) is the camera-frame point
d * ((u + 0.5 - cx) / fx, -(v + 0.5 - cy) / fy, -1); the frame's camera -> pelvis pose
(measured waist joints, kinematics.CameraChain) takes it to the pelvis frame.

An object's estimate: the detection's point back-projected (`point`, on the visible
surface) and the axis-aligned box, in the pelvis frame, of all its back-projected pixels
(`lower`, `upper`, `centre`). From the elevated head camera a box-like object shows its
front face and its top, so that box spans the object's depth (the top) and height (the
front): its centre is the object's centre to within a pixel's footprint. A mask
(segmentation) selects the pixels exactly; a bounding box alone (VLM) keeps the pixels
whose depth is within `depth_band_m` of the point's and trims the 5 % tails.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handoff_tools.planner.detector import Detection2D
from handoff_tools.planner.errors import PerceptionError
from handoff_tools.planner.head_camera import CameraFrame

_WINDOW = 2            # half-size of the window a depth-less point takes its depth from, pixels


@dataclass(frozen=True)
class ObjectEstimate:
    label: str
    point: np.ndarray        # pelvis frame, the detection's point on the visible surface
    centre: np.ndarray       # pelvis frame, centre of `lower`..`upper`
    lower: np.ndarray
    upper: np.ndarray
    num_points: int

    @property
    def size(self) -> np.ndarray:
        return self.upper - self.lower


def camera_to_pelvis(frame: CameraFrame, points_camera: np.ndarray) -> np.ndarray:
    pose = frame.pelvis_from_camera
    return points_camera @ pose[:3, :3].T + pose[:3, 3]


def back_project(frame: CameraFrame, u: np.ndarray, v: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Pelvis-frame points [..., 3] of pixels (u, v) at the given optical-axis depths."""
    rays = frame.intrinsics.rays(u, v)
    return camera_to_pelvis(frame, rays * np.asarray(depth, float)[..., None])


def _point_depth(frame: CameraFrame, u: int, v: int, mask: np.ndarray | None) -> float:
    depth = frame.depth
    d = depth[v, u]
    if np.isfinite(d) and (mask is None or mask[v, u]):
        return float(d)
    rows = slice(max(v - _WINDOW, 0), v + _WINDOW + 1)
    cols = slice(max(u - _WINDOW, 0), u + _WINDOW + 1)
    window = depth[rows, cols]
    if mask is not None:
        window = np.where(mask[rows, cols], window, np.nan)
    if not np.isfinite(window).any():
        raise PerceptionError(f"no depth at pixel ({u}, {v}) (outside the camera's range or background)")
    return float(np.nanmedian(window))


def pixel_to_pelvis(frame: CameraFrame, u: float, v: float) -> np.ndarray:
    """One pixel's pelvis-frame point (its own depth, or the median of a small window)."""
    ui, vi = _pixel(frame, u, v)
    return back_project(frame, np.array(ui), np.array(vi), np.array(_point_depth(frame, ui, vi, None)))


def _pixel(frame: CameraFrame, u: float, v: float) -> tuple[int, int]:
    ui, vi = int(np.floor(u)), int(np.floor(v))
    if not (0 <= ui < frame.intrinsics.width and 0 <= vi < frame.intrinsics.height):
        raise PerceptionError(f"pixel ({u:.1f}, {v:.1f}) outside the {frame.intrinsics.width}x"
                              f"{frame.intrinsics.height} image")
    return ui, vi


def locate(frame: CameraFrame, detection: Detection2D, depth_band_m: float = 0.15) -> ObjectEstimate:
    """The detection's object in the pelvis frame (see the module docstring)."""
    ui, vi = _pixel(frame, *detection.point)
    point_depth = _point_depth(frame, ui, vi, detection.mask)
    if detection.mask is not None:
        selected = detection.mask & np.isfinite(frame.depth)
        tail = 0.0
    else:
        u0, v0, u1, v1 = (int(round(c)) for c in detection.box) if detection.box else (ui, vi, ui + 1, vi + 1)
        selected = np.zeros(frame.depth.shape, bool)
        selected[max(v0, 0):max(v1, 0), max(u0, 0):max(u1, 0)] = True
        with np.errstate(invalid="ignore"):
            selected &= np.abs(frame.depth - point_depth) <= depth_band_m
        tail = 5.0
    rows, cols = np.nonzero(selected)
    if rows.size == 0:
        raise PerceptionError(f"'{detection.label}': no pixel with depth in its detection")
    points = back_project(frame, cols, rows, frame.depth[rows, cols])
    lower = np.percentile(points, tail, axis=0)
    upper = np.percentile(points, 100.0 - tail, axis=0)
    point = back_project(frame, np.array(ui), np.array(vi), np.array(point_depth))
    return ObjectEstimate(detection.label, point, (lower + upper) / 2.0, lower, upper, int(rows.size))
