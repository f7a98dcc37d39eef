"""Quaternion helpers (w, x, y, z) the tasks' observations and rewards share."""
from __future__ import annotations

import torch

from mjlab.utils.lab_api.math import quat_conjugate, quat_mul


def roll_pitch(quat_wxyz: torch.Tensor) -> torch.Tensor:
    w, x, y, z = quat_wxyz.unbind(-1)
    roll = torch.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = torch.asin((2 * (w * y - z * x)).clamp(-1, 1))
    return torch.stack([roll, pitch], -1)


def yaw_quat(quat_wxyz: torch.Tensor) -> torch.Tensor:
    """The heading part of a rotation, as a quaternion about z."""
    w, x, y, z = quat_wxyz.unbind(-1)
    yaw = torch.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return torch.stack([torch.cos(yaw / 2), torch.zeros_like(yaw), torch.zeros_like(yaw), torch.sin(yaw / 2)], -1)


def quat_error_vec(q_ref: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """Rotation-vector of q_ref * conj(q) (roll/pitch/yaw error), [N, 3]."""
    e = quat_mul(q_ref, quat_conjugate(q))
    e = torch.where(e[:, :1] < 0, -e, e)
    s = torch.linalg.vector_norm(e[:, 1:], dim=-1, keepdim=True)
    angle = 2 * torch.atan2(s, e[:, :1])
    return e[:, 1:] * angle / s.clamp_min(1e-8)
