"""The WBC task's observations: the actor frame (127) and the critic's privileged extras."""
from __future__ import annotations

import torch

from mjlab.utils.lab_api.math import quat_apply_inverse

from handoff_training.tasks.common.math import roll_pitch, yaw_quat
from handoff_training.tasks.randomization import DomainRandCfg, dr_params
from handoff_training.tasks.wbc.commands import MotionReference, motion_reference


def reference_terms(ref: MotionReference) -> torch.Tensor:
    """[N, 35] = ref root vxy (ref heading frame) 2 | z 1 | roll, pitch 2 | yaw rate (body) 1 | joints 29."""
    q = ref.root_quat_w
    v_h = quat_apply_inverse(yaw_quat(q), ref.root_lin_vel_w)[:, :2]
    w_b = quat_apply_inverse(q, ref.root_ang_vel_w)[:, 2:3]
    z = (ref.root_pos_w[:, 2] - ref.offset[:, 2]).unsqueeze(-1)
    return torch.cat([v_h, z, roll_pitch(q), w_b, ref.joint_pos], -1)


def wbc_frame(env, biased: bool = True, command_name: str = "motion") -> torch.Tensor:
    """Joint positions as the encoders read them (DR encoder bias included: mjlab's position
    action subtracts the bias from the targets, so the actor must see it too); the critic's
    frame uses the true positions (`biased=False`), the bias being in its dr_params."""
    robot = env.scene["robot"]
    d = robot.data
    q = d.joint_pos_biased if biased else d.joint_pos
    return torch.cat([q - d.default_joint_pos, 0.05 * d.joint_vel, roll_pitch(d.root_link_quat_w),
                      0.25 * env.scene["robot/imu_ang_vel"].data, env.action_manager.action,
                      reference_terms(motion_reference(env, command_name))], -1)


def ref_key_body_pos_b(env, command_name: str = "motion") -> torch.Tensor:
    """Reference key-body positions in the (reference) root frame, 9 x 3."""
    ref = motion_reference(env, command_name)
    rel = ref.body_pos_w[:, ref.key_ids] - ref.root_pos_w.unsqueeze(1)
    q = ref.root_quat_w.unsqueeze(1).expand(-1, rel.shape[1], -1)
    return quat_apply_inverse(q, rel).reshape(env.num_envs, -1)


def wbc_critic_extras(env, dr_cfg: DomainRandCfg = DomainRandCfg(), command_name: str = "motion") -> torch.Tensor:
    robot = env.scene["robot"]
    ref = motion_reference(env, command_name)
    root_pose = torch.cat([ref.root_pos_w - env.scene.env_origins, ref.root_quat_w], -1)
    return torch.cat([robot.data.root_link_lin_vel_b, root_pose, ref_key_body_pos_b(env, command_name),
                      dr_params(env, dr_cfg)], -1)
