"""The WBC task's rewards: the B.1 table (tracking kernels here, the regularisation kernels it
shares with the student in tasks/common/rewards.py)."""
from __future__ import annotations

import math
import re

import torch

from mjlab.envs import mdp as envs_mdp
from mjlab.managers.reward_manager import RewardTermCfg
from mjlab.utils.lab_api.math import quat_apply_inverse

from handoff_training.tasks.common.indices import cached
from handoff_training.tasks.common.math import quat_error_vec
from handoff_training.tasks.common.rewards import (air_time_bonus, ang_vel_xy, ankle_dof_acc, ankle_dof_vel,
                                                   dof_pos_limits_gauss, dof_torque_limits, feet_contact_forces,
                                                   feet_slip, feet_stumble, self_collisions)
from handoff_training.tasks.wbc.commands import motion_reference
from handoff_training.tasks.wbc.config import WbcTaskCfg
from handoff_training.tasks.wbc.observations import ref_key_body_pos_b


def _joint_w(env, cfg: WbcTaskCfg) -> torch.Tensor:
    """w_i of the joint kernels in the robot's joint order (regex -> w, default 1)."""
    def build():
        names = env.scene["robot"].joint_names
        w = [next((v for pat, v in cfg.joint_weights.items() if re.fullmatch(pat, n)), 1.0) for n in names]
        return torch.tensor(w, device=env.device)
    return cached(env, ("wbc_joint_weights", tuple(cfg.joint_weights.items())), build)


def tracking_joint_dof(env, cfg: WbcTaskCfg = WbcTaskCfg(), command_name: str = "motion"):
    w = _joint_w(env, cfg)
    err = motion_reference(env, command_name).joint_pos - env.scene["robot"].data.joint_pos
    return torch.exp(-0.15 * (w.square() * err.square()).sum(-1))


def tracking_joint_vel(env, cfg: WbcTaskCfg = WbcTaskCfg(), command_name: str = "motion"):
    w = _joint_w(env, cfg)
    err = motion_reference(env, command_name).joint_vel - env.scene["robot"].data.joint_vel
    return torch.exp(-0.01 * (w.square() * err.square()).sum(-1))


def tracking_root_translation_z(env, command_name: str = "motion"):
    ref_z = motion_reference(env, command_name).root_pos_w[:, 2]
    return torch.exp(-5.0 * (ref_z - env.scene["robot"].data.root_link_pos_w[:, 2]).square())


def tracking_root_rotation(env, command_name: str = "motion"):
    err = quat_error_vec(motion_reference(env, command_name).root_quat_w, env.scene["robot"].data.root_link_quat_w)
    return torch.exp(-5.0 * err.square().sum(-1))


def tracking_root_linear_vel(env, sigma: float = 1.0, command_name: str = "motion"):
    err = motion_reference(env, command_name).root_lin_vel_w - env.scene["robot"].data.root_link_lin_vel_w
    return torch.exp(-err.square().sum(-1) / sigma**2)


def tracking_root_angular_vel(env, sigma: float = math.pi, command_name: str = "motion"):
    err = motion_reference(env, command_name).root_ang_vel_w - env.scene["robot"].data.root_link_ang_vel_w
    return torch.exp(-err.square().sum(-1) / sigma**2)


def tracking_keybody_pos(env, command_name: str = "motion"):
    robot = env.scene["robot"]
    ref = motion_reference(env, command_name)
    rel = robot.data.body_link_pos_w[:, ref.key_ids] - robot.data.root_link_pos_w.unsqueeze(1)
    q = robot.data.root_link_quat_w.unsqueeze(1).expand(-1, rel.shape[1], -1)
    mine = quat_apply_inverse(q, rel).reshape(env.num_envs, -1)
    return torch.exp(-10.0 * (ref_key_body_pos_b(env, command_name) - mine).square().sum(-1))


def tracking_keybody_pos_global(env, command_name: str = "motion"):
    robot = env.scene["robot"]
    ref = motion_reference(env, command_name)
    err = ref.body_pos_w[:, ref.key_ids] - robot.data.body_link_pos_w[:, ref.key_ids]
    return torch.exp(-10.0 * err.square().sum(-1).sum(-1))


def feet_air_time(env, target: float = 0.5, command_name: str = "motion"):
    """Swing-time bonus at touchdown, gated on the reference moving (no bonus for stepping in place)."""
    moving = torch.linalg.vector_norm(motion_reference(env, command_name).root_lin_vel_w[:, :2], dim=-1) > 0.1
    return air_time_bonus(env, target) * moving.float()


def wbc_reward_terms(cfg: WbcTaskCfg) -> dict:
    funcs = {
        "tracking_joint_dof": (tracking_joint_dof, {"cfg": cfg}), "tracking_joint_vel": (tracking_joint_vel, {"cfg": cfg}),
        "tracking_root_translation_z": (tracking_root_translation_z, {}),
        "tracking_root_rotation": (tracking_root_rotation, {}),
        "tracking_root_linear_vel": (tracking_root_linear_vel, {}),
        "tracking_root_angular_vel": (tracking_root_angular_vel, {}),
        "tracking_keybody_pos": (tracking_keybody_pos, {}),
        "tracking_keybody_pos_global": (tracking_keybody_pos_global, {}),
        "alive": (envs_mdp.is_alive, {}), "feet_slip": (feet_slip, {}),
        "feet_contact_forces": (feet_contact_forces, {}), "feet_stumble": (feet_stumble, {}),
        "dof_pos_limits": (dof_pos_limits_gauss, {}), "dof_torque_limits": (dof_torque_limits, {}),
        "dof_vel": (envs_mdp.joint_vel_l2, {}), "dof_acc": (envs_mdp.joint_acc_l2, {}),
        "action_rate_l2": (envs_mdp.action_rate_l2, {}), "joint_limit": (envs_mdp.joint_pos_limits, {}),
        "self_collisions": (self_collisions, {}),
        "feet_air_time": (feet_air_time, {"target": cfg.air_time_target_s}),
        "ang_vel_xy": (ang_vel_xy, {}), "ankle_dof_acc": (ankle_dof_acc, {}), "ankle_dof_vel": (ankle_dof_vel, {}),
    }
    missing = set(cfg.reward_weights) - set(funcs)
    if missing:
        raise ValueError(f"unknown WBC reward terms {sorted(missing)}")
    return {k: RewardTermCfg(func=funcs[k][0], weight=w, params=funcs[k][1]) for k, w in cfg.reward_weights.items()}
