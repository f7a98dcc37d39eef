"""The student task's observations: the 107-D contract frame (actor: 11 frames, frame_major) and
the critic's privileged terms."""
from __future__ import annotations

import torch

from mjlab.utils.lab_api.math import quat_apply_inverse

from handoff_training.tasks.common.indices import contract_joint_ids, wrist_body_ids
from handoff_training.tasks.student.commands import HandoffCommand, handoff_command


def proprio(env, biased: bool = True) -> dict[str, torch.Tensor]:
    """Unscaled contract terms from the env, joints in contract order. Joint positions as the
    encoders read them (with the DR encoder bias, which the action term subtracts from the
    targets, as on the robot) unless `biased=False` (the critic's true positions)."""
    robot = env.scene["robot"]
    ids = contract_joint_ids(env)
    q = robot.data.joint_pos_biased if biased else robot.data.joint_pos
    return {
        "joint_pos_rel": q[:, ids] - robot.data.default_joint_pos[:, ids],
        "joint_vel": robot.data.joint_vel[:, ids],
        "projected_gravity": robot.data.projected_gravity_b,
        "base_ang_vel": env.scene["robot/imu_ang_vel"].data,
        "last_action": env.action_manager.action,
    }


def student_frame(env, command_name: str = "handoff", biased: bool = True) -> torch.Tensor:
    """One 107-D frame in the contract's term order and scales (`biased`: see `proprio`)."""
    p = proprio(env, biased)
    cmd: HandoffCommand = env.command_manager.get_term(command_name)
    return torch.cat([p["joint_pos_rel"], 0.05 * p["joint_vel"], p["projected_gravity"], 0.25 * p["base_ang_vel"],
                      p["last_action"], cmd.command, cmd.gait_features()], dim=-1)


def wrist_pos_pelvis(env) -> torch.Tensor:
    robot = env.scene["robot"]
    rel = robot.data.body_link_pos_w[:, wrist_body_ids(env)] - robot.data.root_link_pos_w.unsqueeze(1)
    quat = robot.data.root_link_quat_w.unsqueeze(1).expand(-1, 2, -1)
    return quat_apply_inverse(quat, rel).reshape(-1, 6)


def critic_extras(env) -> torch.Tensor:
    """Privileged: base linear velocity, root height, wrist positions (pelvis frame)."""
    robot = env.scene["robot"]
    return torch.cat([robot.data.root_link_lin_vel_b, robot.data.root_link_pos_w[:, 2:3], wrist_pos_pelvis(env)], -1)


def recovery_flag(env, command_name: str = "handoff") -> torch.Tensor:
    """Privileged [N, 1]: the per-env recovery flag (A.4's context). Flagged envs have no fall
    termination, so their value differs also after the fall delay has run out."""
    return handoff_command(env, command_name).recover.float().unsqueeze(-1)
