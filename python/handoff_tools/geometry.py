"""Quaternion and rotation helpers, one set for the whole tooling.

Quaternions are (w, x, y, z), MuJoCo's and the LCM messages' order, and rotate body -> world.
Every function takes one quaternion (4,) or a batch (..., 4) and keeps the batch shape.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["quat_conj", "quat_mul", "quat_to_matrix", "tilt_and_yaw", "yaw_from_matrix", "yaw_from_quat",
           "yaw_quat", "pitch_quat"]


def quat_to_matrix(q, normalize: bool = True) -> np.ndarray:
    """(..., 4) wxyz -> (..., 3, 3) rotation matrix. `normalize` divides by the norm first, so
    a slightly off-unit quaternion (an IMU's, a sum of noisy ones) still gives a rotation;
    False uses the components as they are (unit quaternions straight from the physics)."""
    q = np.asarray(q, dtype=float)
    if normalize:
        # One quaternion by its vector norm, a batch by row norms: numpy sums the two in a
        # different order, and callers' results are compared bit for bit.
        q = q / (np.linalg.norm(q) if q.ndim == 1 else np.linalg.norm(q, axis=-1, keepdims=True))
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def quat_mul(a, b) -> np.ndarray:
    """Hamilton product a * b (apply b, then a)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    aw, ax, ay, az = (a[..., i] for i in range(4))
    bw, bx, by, bz = (b[..., i] for i in range(4))
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], -1)


def quat_conj(q) -> np.ndarray:
    """The conjugate (the inverse of a unit quaternion)."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., :1], -q[..., 1:]], -1)


def yaw_quat(yaw) -> np.ndarray:
    """Rotation by `yaw` about world z."""
    yaw = np.asarray(yaw, dtype=float)
    zero = np.zeros_like(yaw)
    return np.stack([np.cos(yaw / 2), zero, zero, np.sin(yaw / 2)], -1)


def pitch_quat(angle) -> np.ndarray:
    """Rotation by `angle` about y."""
    angle = np.asarray(angle, dtype=float)
    zero = np.zeros_like(angle)
    return np.stack([np.cos(angle / 2), zero, np.sin(angle / 2), zero], -1)


def yaw_from_matrix(r) -> np.ndarray | float:
    """Heading of the body x axis in the world XY plane, from (..., 3, 3) rotation matrices."""
    r = np.asarray(r, dtype=float)
    return np.arctan2(r[..., 1, 0], r[..., 0, 0])


def yaw_from_quat(q) -> float:
    """Heading (rotation about world z) of one unit wxyz quaternion: `yaw_from_matrix` of its
    matrix, without building the matrix."""
    w, x, y, z = (float(v) for v in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def tilt_and_yaw(quat_wxyz) -> tuple[float, float]:
    """Angle between the body z axis and world up, and the heading (yaw) of its x axis."""
    r = quat_to_matrix(quat_wxyz)
    tilt = math.acos(max(-1.0, min(1.0, float(r[2, 2]))))
    yaw = math.atan2(float(r[1, 0]), float(r[0, 0]))
    return tilt, yaw
