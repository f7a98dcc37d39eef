"""The loco task's own B.2 reward terms (the rest are mjlab's velocity-task terms)."""
from __future__ import annotations

import torch

from mjlab.utils.lab_api.math import quat_apply_inverse

from handoff_training.tasks.common.indices import body_ids, contract_joint_ids
from handoff_training.tasks.loco.commands import LocoCommand
from handoff_training.tasks.loco.config import BODY_DOF, FEET, KNEES


def _vel_norm(env, command_name: str) -> torch.Tensor:
    return torch.linalg.vector_norm(env.command_manager.get_command(command_name), dim=-1)


def _body_dev(env) -> torch.Tensor:
    robot = env.scene["robot"]
    ids = contract_joint_ids(env)[:BODY_DOF]
    return robot.data.joint_pos[:, ids] - robot.data.default_joint_pos[:, ids]


def pose_penalty(env, std_standing: float = 0.1, std_walking: float = 0.3, command_name: str = "twist") -> torch.Tensor:
    """Body-joint deviation from default, mean((dq / sigma)^2), sigma by gait (standing vs walking)."""
    std = torch.where(_vel_norm(env, command_name) < 0.1, std_standing, std_walking).unsqueeze(-1)
    return (_body_dev(env) / std).square().mean(-1)


def stand_pose(env, command_name: str = "twist") -> torch.Tensor:
    return _body_dev(env).abs().sum(-1) * (_vel_norm(env, command_name) < 0.1).float()


def _contact(env) -> torch.Tensor:
    return env.scene["feet_ground_contact"].data.found > 0       # [N, 2]


def flat_foot(env) -> torch.Tensor:
    """Foot tilt on contact: squared tangential component of gravity in each foot frame."""
    q = env.scene["robot"].data.body_link_quat_w[:, body_ids(env, FEET)]      # [N, 2, 4]
    g = torch.tensor([0.0, 0.0, -1.0], device=env.device).expand(q.shape[0], 2, 3)
    g_b = quat_apply_inverse(q.reshape(-1, 4), g.reshape(-1, 3)).reshape(-1, 2, 3)
    return (g_b[..., :2].square().sum(-1) * _contact(env).float()).sum(-1)


def gait_phase_contact(env, stance_ratio: float = 0.6, command_name: str = "twist") -> torch.Tensor:
    """Fraction of feet whose contact matches the gait phase's expected stance."""
    cmd: LocoCommand = env.command_manager.get_term(command_name)
    return (cmd.stance(stance_ratio) == _contact(env)).float().mean(-1)


def _lateral_band(env, names, lo: float, hi: float) -> torch.Tensor:
    """B.2 lists these as penalties with positive weight: taken as a bounded reward
    exp(-20 d), d = distance of the pelvis-frame lateral separation outside [lo, hi] (1 inside)."""
    robot = env.scene["robot"]
    p = robot.data.body_link_pos_w[:, body_ids(env, names)]
    rel = quat_apply_inverse(robot.data.root_link_quat_w, p[:, 0] - p[:, 1])
    d = (lo - rel[:, 1].abs()).clamp_min(0) + (rel[:, 1].abs() - hi).clamp_min(0)
    return torch.exp(-20.0 * d)


def feet_distance_lateral(env, lo: float = 0.2, hi: float = 0.35) -> torch.Tensor:
    return _lateral_band(env, FEET, lo, hi)


def knee_distance_lateral(env, lo: float = 0.2, hi: float = 0.35) -> torch.Tensor:
    return _lateral_band(env, KNEES, lo, hi)
