"""The recovery task's observations: the 96-D frame (actor: 4 frames) and the critic's extras."""
from __future__ import annotations

import torch

from handoff_training.amp.features import AMP_BODY_NAMES, ANCHOR_BODY, NUM_BODIES, robot_features
from handoff_training.tasks.common.indices import body_ids, cached, contract_joint_ids


def recovery_frame(env, biased: bool = True, command_name: str = "twist") -> torch.Tensor:
    """Joint positions as the encoders read them (the position action subtracts the DR bias from
    the targets; distillation feeds the student env's biased readings); `biased=False`: true
    positions, for the critic."""
    robot = env.scene["robot"]
    ids = contract_joint_ids(env)
    q = robot.data.joint_pos_biased if biased else robot.data.joint_pos
    return torch.cat([env.scene["robot/imu_ang_vel"].data, robot.data.projected_gravity_b,
                      env.command_manager.get_command(command_name),
                      q[:, ids] - robot.data.default_joint_pos[:, ids],
                      robot.data.joint_vel[:, ids], env.action_manager.action], -1)


def recovery_frame_from_proprio(p: dict[str, torch.Tensor], twist: torch.Tensor) -> torch.Tensor:
    """The same frame from the student env's proprio dict (tasks/student/observations.py `proprio`)."""
    return torch.cat([p["base_ang_vel"], p["projected_gravity"], twist, p["joint_pos_rel"], p["joint_vel"],
                      p["last_action"]], -1)


def amp_bodies(env) -> tuple[torch.Tensor, int]:
    """The 13 AMP bodies' indices and the anchor body's."""
    anchor = lambda: env.scene["robot"].find_bodies((ANCHOR_BODY,), preserve_order=True)[0][0]
    return cached(env, "amp_bodies", lambda: (body_ids(env, AMP_BODY_NAMES), anchor()))


def critic_bodies(env) -> torch.Tensor:
    """13 body positions (39) and 6-D rotations (78) in the anchor frame."""
    f = robot_features(env.scene["robot"], *amp_bodies(env)).reshape(env.num_envs, NUM_BODIES, 15)
    return torch.cat([f[..., 0:3].flatten(1), f[..., 3:9].flatten(1)], -1)


def base_lin_vel(env) -> torch.Tensor:
    return env.scene["robot"].data.root_link_lin_vel_b
