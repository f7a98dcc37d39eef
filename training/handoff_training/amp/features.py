"""AMP discriminator features (paper A.3): 13 bodies x (position 3, 6-D rotation, linear velocity 3,
angular velocity 3) = 195-D per frame, all expressed in the anchor body's frame.

"Body frame" is taken as the torso_link anchor frame (the anchor of the task reward, as in
amp_mjlab): p = R_a^T (p_b - p_a), R = R_a^T R_b -> its first two rows (6-D), v = R_a^T v_b,
w = R_a^T w_b (world-frame body velocities rotated into the anchor frame).
Quaternions are (w, x, y, z) as in MuJoCo / mjlab.
"""
from __future__ import annotations

import torch

AMP_BODY_NAMES: tuple[str, ...] = (
    "pelvis",
    "left_hip_roll_link", "left_knee_link", "left_ankle_roll_link",
    "right_hip_roll_link", "right_knee_link", "right_ankle_roll_link",
    "left_shoulder_roll_link", "left_elbow_link", "left_wrist_yaw_link",
    "right_shoulder_roll_link", "right_elbow_link", "right_wrist_yaw_link",
)
ANCHOR_BODY = "torso_link"
NUM_BODIES = len(AMP_BODY_NAMES)
PER_BODY = 3 + 6 + 3 + 3
FEATURE_DIM = NUM_BODIES * PER_BODY     # 195; the discriminator sees (s, s') = 390


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """(..., 4) wxyz -> (..., 3, 3)."""
    q = q / torch.linalg.vector_norm(q, dim=-1, keepdim=True).clamp_min(1e-9)
    w, x, y, z = q.unbind(-1)
    return torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], -1).reshape(*q.shape[:-1], 3, 3)


def body_features(body_pos: torch.Tensor, body_quat: torch.Tensor, body_lin_vel: torch.Tensor,
                  body_ang_vel: torch.Tensor, anchor_pos: torch.Tensor, anchor_quat: torch.Tensor) -> torch.Tensor:
    """World-frame body states [N, B, 3|4] + anchor pose [N, 3|4] -> [N, B * 15] anchor-frame features."""
    r_a = quat_to_matrix(anchor_quat)                   # [N, 3, 3]
    r_at = r_a.transpose(-1, -2).unsqueeze(1)           # [N, 1, 3, 3]
    rel = lambda v: (r_at @ v.unsqueeze(-1)).squeeze(-1)  # noqa: E731
    pos = rel(body_pos - anchor_pos.unsqueeze(1))
    rot = (r_at @ quat_to_matrix(body_quat))[..., :2, :].flatten(-2)   # two rows of R_rel
    feats = torch.cat([pos, rot, rel(body_lin_vel), rel(body_ang_vel)], -1)   # [N, B, 15]
    return feats.flatten(1)


def robot_features(robot, body_ids: torch.Tensor, anchor_id: int) -> torch.Tensor:
    """The features of an mjlab Entity's current state."""
    d = robot.data
    return body_features(d.body_link_pos_w[:, body_ids], d.body_link_quat_w[:, body_ids],
                         d.body_link_lin_vel_w[:, body_ids], d.body_link_ang_vel_w[:, body_ids],
                         d.body_link_pos_w[:, anchor_id], d.body_link_quat_w[:, anchor_id])
