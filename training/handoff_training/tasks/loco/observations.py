"""The loco task's observations: the 86-D frame (actor) and the critic's extras."""
from __future__ import annotations

import torch

from handoff_training.tasks.common.indices import contract_joint_ids
from handoff_training.tasks.loco.commands import LocoCommand
from handoff_training.tasks.loco.config import BODY_DOF


def loco_frame(env, biased: bool = True, command_name: str = "twist") -> torch.Tensor:
    """Joint positions as the encoders read them (mjlab's position action subtracts the DR bias
    from the targets, and distillation feeds the student env's biased readings); `biased=False`:
    the true positions, for the critic (the bias is in its dr_params)."""
    robot = env.scene["robot"]
    ids = contract_joint_ids(env)
    cmd: LocoCommand = env.command_manager.get_term(command_name)
    q = robot.data.joint_pos_biased if biased else robot.data.joint_pos
    return torch.cat([robot.data.projected_gravity_b, env.scene["robot/imu_ang_vel"].data, cmd.command,
                      q[:, ids] - robot.data.default_joint_pos[:, ids],
                      robot.data.joint_vel[:, ids], env.action_manager.action, cmd.gait_features()], -1)


def base_lin_vel(env) -> torch.Tensor:
    return env.scene["robot"].data.root_link_lin_vel_b


def loco_frame_from_proprio(p: dict[str, torch.Tensor], twist: torch.Tensor, gait: torch.Tensor) -> torch.Tensor:
    """The same frame from the student env's proprio dict (last action: its body slice)."""
    return torch.cat([p["projected_gravity"], p["base_ang_vel"], twist, p["joint_pos_rel"], p["joint_vel"],
                      p["last_action"][:, :BODY_DOF], gait], -1)
