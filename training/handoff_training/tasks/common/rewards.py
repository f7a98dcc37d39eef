"""Reward kernels the WBC teacher and the student share: B.1's regularisation terms (feet,
joint limits, torques, self-collisions, swing time, ankle rates)."""
from __future__ import annotations

import torch

from handoff_training.rewards.stability import joint_torque_limits
from handoff_training.tasks.common.indices import cached

ANKLE_JOINT_RE = r".*_ankle_.*_joint"


def _feet(env):
    return env.scene["feet_ground_contact"].data


def feet_slip(env, sigma: float = 0.1):
    """1 - exp(-|v_t|^2/s^2) summed over feet in contact (an exp-shaped cost in [0, 2])."""
    robot = env.scene["robot"]
    ids = robot.find_bodies(("left_ankle_roll_link", "right_ankle_roll_link"), preserve_order=True)[0]
    v = robot.data.body_link_lin_vel_w[:, ids, :2].square().sum(-1)
    contact = (_feet(env).found > 0).float().reshape(env.num_envs, -1)[:, :2]
    return ((1 - torch.exp(-v / sigma**2)) * contact).sum(-1)


def feet_contact_forces(env, clip_n: float = 500.0):
    f = torch.linalg.vector_norm(_feet(env).force, dim=-1)
    return f.clamp(max=clip_n).sum(-1)


def feet_stumble(env, ratio: float = 4.0):
    """Stumbling: horizontal contact force above ratio x the vertical one (a foot hitting an edge)
    - the paper's "contact transitions outside expected stance" on flat ground."""
    f = _feet(env).force
    return (torch.linalg.vector_norm(f[..., :2], dim=-1) > ratio * f[..., 2].abs()).any(-1).float()


def dof_torque_limits(env, frac: float = 0.95):
    limits = cached(env, "joint_torque_limits", lambda: joint_torque_limits(env))
    robot = env.scene["robot"]
    tau = robot.data.data.qfrc_actuator[:, robot.indexing.joint_v_adr.long()]
    return (tau.abs() - frac * limits).clamp_min(0).sum(-1)


def dof_pos_limits_gauss(env, sigma: float = 0.05):
    """Gaussian-kernel penalty near the soft joint limits: sum exp(-dist^2 / s^2)."""
    d = env.scene["robot"].data
    lo, hi = d.soft_joint_pos_limits[..., 0], d.soft_joint_pos_limits[..., 1]
    dist = torch.minimum(d.joint_pos - lo, hi - d.joint_pos).clamp_min(0)
    return torch.exp(-dist.square() / sigma**2).sum(-1)


def self_collisions(env, threshold: float = 10.0):
    f = env.scene["self_collision"].data.force
    return (torch.linalg.vector_norm(f, dim=-1) > threshold).float().reshape(env.num_envs, -1).sum(-1)


def air_time_bonus(env, target: float = 0.5):
    """Swing-time bonus summed over the feet touching down this step: min(last air time, target)."""
    s = _feet(env)
    touchdown = (s.current_contact_time > 0) & (s.current_contact_time <= env.step_dt + 1e-6)
    bonus = ((s.last_air_time - target) * touchdown.float()).clamp(max=0.0) + (touchdown.float() * target)
    return bonus.sum(-1)


def ang_vel_xy(env):
    return env.scene["robot"].data.root_link_ang_vel_b[:, :2].square().sum(-1)


def _ankle_ids(env):
    return cached(env, "ankle_joint_ids", lambda: torch.tensor(env.scene["robot"].find_joints(ANKLE_JOINT_RE)[0],
                                                               device=env.device))


def ankle_dof_acc(env):
    return env.scene["robot"].data.joint_acc[:, _ankle_ids(env)].square().sum(-1)


def ankle_dof_vel(env):
    return env.scene["robot"].data.joint_vel[:, _ankle_ids(env)].square().sum(-1)
