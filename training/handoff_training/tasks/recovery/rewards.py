"""The recovery task's own B.3 reward terms, masked to 0 while an env's fall delay runs."""
from __future__ import annotations

import torch

from mjlab.envs import mdp as envs_mdp
from mjlab.utils.lab_api.math import quat_apply_inverse

from handoff_training.tasks.common.math import yaw_quat
from handoff_training.tasks.delayed_fall import delay_active
from handoff_training.tasks.recovery.observations import amp_bodies


def _active(env) -> torch.Tensor:
    return (~delay_active(env)).float()


def _anchor(env):
    robot = env.scene["robot"]
    a = amp_bodies(env)[1]
    return robot.data.body_link_quat_w[:, a], robot.data.body_link_lin_vel_w[:, a], robot.data.body_link_ang_vel_w[:, a]


def track_anchor_linear_velocity(env, std: float = 1.0, command_name: str = "twist") -> torch.Tensor:
    """exp(-||v_anchor,xy - v_cmd||^2 / std^2), anchor velocity in its yaw frame."""
    q, v, _ = _anchor(env)
    v_yaw = quat_apply_inverse(yaw_quat(q), v)[:, :2]
    cmd = env.command_manager.get_command(command_name)[:, :2]
    return torch.exp(-(v_yaw - cmd).square().sum(-1) / std**2) * _active(env)


def track_anchor_angular_velocity(env, std: float = 3.14, command_name: str = "twist") -> torch.Tensor:
    _, _, w = _anchor(env)
    cmd = env.command_manager.get_command(command_name)[:, 2]
    return torch.exp(-(w[:, 2] - cmd).square() / std**2) * _active(env)


def track_root_height(env, std: float = 0.3) -> torch.Tensor:
    robot = env.scene["robot"]
    z_cmd = robot.data.default_root_state[:, 2]
    return torch.exp(-(robot.data.root_link_pos_w[:, 2] - z_cmd).square() / std**2) * _active(env)


def body_ang_vel_xy(env, std: float = 3.14) -> torch.Tensor:
    """Root roll/pitch rate: B.3 lists (wx^2 + wy^2)/3.14^2 with weight +0.5; a positive weight on a
    squared rate would reward spinning, so it is taken as the bounded kernel exp(-(wx^2 + wy^2)/3.14^2)
    (the amp_mjlab form)."""
    w = env.scene["robot"].data.root_link_ang_vel_b[:, :2]
    return torch.exp(-w.square().sum(-1) / std**2) * _active(env)


def masked_action_rate(env) -> torch.Tensor:
    return envs_mdp.action_rate_l2(env) * _active(env)
