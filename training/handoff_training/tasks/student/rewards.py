"""The student task's rewards (B.4): its task terms here, the TWIST2 regularisation it inherits
from B.1 in tasks/common/rewards.py."""
from __future__ import annotations

import math

import torch

from mjlab.envs import ManagerBasedRlEnvCfg
from mjlab.envs import mdp as envs_mdp
from mjlab.managers.reward_manager import RewardTermCfg

from handoff_training.tasks.common.rewards import (air_time_bonus, ankle_dof_acc, ankle_dof_vel, dof_pos_limits_gauss,
                                                   dof_torque_limits, feet_contact_forces, feet_slip, feet_stumble)
from handoff_training.tasks.delayed_fall import mask_rewards_during_delay
from handoff_training.tasks.student.commands import handoff_command
from handoff_training.tasks.student.config import StudentTaskCfg
from handoff_training.tasks.student.observations import wrist_pos_pelvis


def _cmd(env, command_name: str = "handoff") -> torch.Tensor:
    return env.command_manager.get_command(command_name)


def track_hand_pos(env, std: float = 0.1, command_name: str = "handoff") -> torch.Tensor:
    err = (wrist_pos_pelvis(env) - _cmd(env, command_name)[:, 4:10]).reshape(-1, 2, 3)
    return torch.exp(-err.square().sum(-1).sum(-1) / std**2)


def track_root_z(env, command_name: str = "handoff") -> torch.Tensor:
    return torch.exp(-5.0 * (_cmd(env, command_name)[:, 3] - env.scene["robot"].data.root_link_pos_w[:, 2]).square())


def track_root_rotation(env) -> torch.Tensor:
    """Roll/pitch towards upright (the command holds no orientation): exp(-5 |g_xy|^2)."""
    return torch.exp(-5.0 * env.scene["robot"].data.projected_gravity_b[:, :2].square().sum(-1))


def track_lin_vel(env, std: float = 1.0, command_name: str = "handoff") -> torch.Tensor:
    v = env.scene["robot"].data.root_link_lin_vel_b[:, :2]
    return torch.exp(-(_cmd(env, command_name)[:, :2] - v).square().sum(-1) / std**2)


def track_ang_vel(env, std: float = math.pi, command_name: str = "handoff") -> torch.Tensor:
    w = env.scene["robot"].data.root_link_ang_vel_b[:, 2]
    return torch.exp(-(_cmd(env, command_name)[:, 2] - w).square() / std**2)


def ang_vel_xy_l2(env) -> torch.Tensor:
    return env.scene["robot"].data.root_link_ang_vel_b[:, :2].square().sum(-1)


def gait_phase_contact(env, stance_ratio: float = 0.6, command_name: str = "handoff") -> torch.Tensor:
    """Fraction of feet whose ground contact matches the student gait clock's expected stance
    (the locomotion teacher's kernel; the clock is conditioned on the commanded motion)."""
    contact = env.scene["feet_ground_contact"].data.found > 0
    return (handoff_command(env, command_name).stance(stance_ratio) == contact).float().mean(-1)


def feet_air_time_gait(env, target: float = 0.5, command_name: str = "handoff") -> torch.Tensor:
    """B.1's swing-time bonus (target 0.5 s), gait-gated: paid only while the gait clock runs
    (no bonus for stepping under a stand-still command)."""
    return air_time_bonus(env, target) * (~handoff_command(env, command_name).standing).float()


def student_reward_terms(task: StudentTaskCfg) -> dict[str, RewardTermCfg]:
    funcs = {
        "tracking_hand_pos": (track_hand_pos, {"std": task.hand_pos_std}),
        "tracking_root_translation_z": (track_root_z, {}),
        "tracking_root_rotation": (track_root_rotation, {}),
        "tracking_root_linear_vel": (track_lin_vel, {}),
        "tracking_root_angular_vel": (track_ang_vel, {}),
        "gait_phase_contact": (gait_phase_contact, {"stance_ratio": task.stance_ratio}),
        "alive": (envs_mdp.is_alive, {}), "feet_slip": (feet_slip, {}),
        "feet_contact_forces": (feet_contact_forces, {}), "feet_stumble": (feet_stumble, {}),
        "dof_pos_limits": (dof_pos_limits_gauss, {}), "dof_torque_limits": (dof_torque_limits, {}),
        "dof_vel": (envs_mdp.joint_vel_l2, {}), "dof_acc": (envs_mdp.joint_acc_l2, {}),
        "action_rate_l2": (envs_mdp.action_rate_l2, {}),
        "feet_air_time": (feet_air_time_gait, {"target": task.air_time_target_s}),
        "ang_vel_xy": (ang_vel_xy_l2, {}), "ankle_dof_acc": (ankle_dof_acc, {}),
        "ankle_dof_vel": (ankle_dof_vel, {}),
    }
    weights = dict(task.reward_weights)
    if not task.gait_phase_contact:
        weights.pop("gait_phase_contact", None)
    missing = set(weights) - set(funcs)
    if missing:
        raise ValueError(f"unknown student reward terms {sorted(missing)}")
    return {k: RewardTermCfg(func=funcs[k][0], weight=w, params=funcs[k][1]) for k, w in weights.items()}


def finalize_rewards(env_cfg) -> ManagerBasedRlEnvCfg:
    """Delay-mask every reward term when the fallen resets are on; call again after adding terms
    (stability stack, ablations) - wrapped terms are left as they are."""
    if env_cfg.commands["handoff"].fallen_reset.enabled:
        env_cfg.rewards = mask_rewards_during_delay(env_cfg.rewards)
    return env_cfg
