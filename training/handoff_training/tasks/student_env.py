"""The HANDOFF student task on mjlab (paper appendices A.4 and B.4).

Built on mjlab's G1 flat velocity config (same scene, sim settings, sensors, reset and
startup-randomisation events), with the velocity task's command, observations, actions,
rewards and curriculum replaced by the student's:
  * command `handoff`: the 10-D c = [vx, vy, wz, z, pL(3), pR(3)] sampled per the
    student contract's ranges, plus the gait clock and the per-env recovery flag (context);
  * actor observation: one 107-D frame term (contract terms and scales, contract joint
    order) with an 11-frame history, which mjlab flattens oldest-first = frame_major;
  * action: joint position targets in contract joint order, scale 0.25 effort/kp;
  * rewards: the B.4 task terms and the inherited TWIST2 regularisation (subset, see below).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
import yaml

from mjlab.envs import ManagerBasedRlEnvCfg
from mjlab.envs import mdp as envs_mdp
from mjlab.envs.mdp.actions import JointPositionActionCfg
from mjlab.managers.command_manager import CommandTerm, CommandTermCfg
from mjlab.managers.observation_manager import ObservationGroupCfg, ObservationTermCfg
from mjlab.managers.reward_manager import RewardTermCfg
from mjlab.managers.termination_manager import TerminationTermCfg
from mjlab.tasks.velocity import mdp as vel_mdp
from mjlab.utils.lab_api.math import quat_apply_inverse

from handoff_training.export import TEMPLATE

_CONTRACT = yaml.safe_load(TEMPLATE.read_text())
JOINT_NAMES: tuple[str, ...] = tuple(_CONTRACT["joint_names"])
COMMAND_HOLD: tuple[float, ...] = tuple(_CONTRACT["command"]["hold"])
WRIST_BODIES = ("left_wrist_yaw_link", "right_wrist_yaw_link")


def _contract_ranges() -> tuple[tuple[float, float], ...]:
    r = _CONTRACT["command"]["ranges"]
    return (tuple(r["vx"]), tuple(r["vy"]), tuple(r["wz"]), tuple(r["z"]),
            *(tuple(x) for x in r["left_wrist"]), *(tuple(x) for x in r["right_wrist"]))


# ----------------------------------------------------------------------------- command

@dataclass(kw_only=True)
class HandoffCommandCfg(CommandTermCfg):
    entity_name: str = "robot"
    resampling_time_range: tuple[float, float] = (3.0, 8.0)
    ranges: tuple[tuple[float, float], ...] = field(default_factory=_contract_ranges)
    hold: tuple[float, ...] = COMMAND_HOLD
    rel_standing_envs: float = 0.2     # velocity part zero (alpha ~ 0: WBC teacher regime)
    rel_hold_upper_envs: float = 0.5   # z and wrists at the hold values (plain walking)
    rel_recover_envs: float = 0.2      # recovery flag at reset (paper C.2)
    gait_period_s: float = float(_CONTRACT["gait"]["period_s"])
    gait_offsets: tuple[float, float] = tuple(_CONTRACT["gait"]["offsets"])
    stand_still_lin: float = float(_CONTRACT["gait"]["stand_still_lin"])
    stand_still_ang: float = float(_CONTRACT["gait"]["stand_still_ang"])

    def build(self, env) -> "HandoffCommand":
        return HandoffCommand(self, env)


class HandoffCommand(CommandTerm):
    cfg: HandoffCommandCfg

    def __init__(self, cfg: HandoffCommandCfg, env) -> None:
        super().__init__(cfg, env)
        self.robot = env.scene[cfg.entity_name]
        n, dev = self.num_envs, self.device
        self.lo = torch.tensor([r[0] for r in cfg.ranges], device=dev)
        self.hi = torch.tensor([r[1] for r in cfg.ranges], device=dev)
        self.hold = torch.tensor(cfg.hold, device=dev)
        self.command_buf = self.hold.repeat(n, 1)
        self.recover = torch.zeros(n, dtype=torch.bool, device=dev)
        self.offsets = torch.tensor(cfg.gait_offsets, device=dev)
        self.phase = self.offsets.repeat(n, 1)
        self.standing = torch.zeros(n, dtype=torch.bool, device=dev)
        self.phase_dt = 2.0 * math.pi * env.step_dt / cfg.gait_period_s
        self.metrics["error_vel_xy"] = torch.zeros(n, device=dev)
        self.metrics["error_wz"] = torch.zeros(n, device=dev)

    @property
    def command(self) -> torch.Tensor:
        return self.command_buf

    def gait_features(self) -> torch.Tensor:
        s, c = torch.sin(self.phase), torch.cos(self.phase)
        return torch.stack([s[:, 0], c[:, 0], s[:, 1], c[:, 1]], dim=-1)

    def reset(self, env_ids):
        if env_ids is None:
            env_ids = torch.arange(self.num_envs, device=self.device)
        self.recover[env_ids] = torch.rand(len(env_ids), device=self.device) < self.cfg.rel_recover_envs
        self.phase[env_ids] = self.offsets
        self.standing[env_ids] = False
        return super().reset(env_ids)

    def _resample_command(self, env_ids: torch.Tensor) -> None:
        k = len(env_ids)
        u = torch.rand(k, self.lo.numel(), device=self.device)
        cmd = self.lo + (self.hi - self.lo) * u
        standing = torch.rand(k, device=self.device) < self.cfg.rel_standing_envs
        cmd[standing, 0:3] = 0.0
        hold_upper = torch.rand(k, device=self.device) < self.cfg.rel_hold_upper_envs
        cmd[hold_upper, 3:] = self.hold[3:]
        self.command_buf[env_ids] = cmd

    def _update_command(self, env_ids) -> None:
        """Advance the gait clock exactly as the runtime does (GaitClock.advance)."""
        ids = slice(None) if env_ids is None else env_ids
        phase = self.phase[ids] + self.phase_dt
        phase = torch.fmod(phase + math.pi, 2 * math.pi) - math.pi
        cmd = self.command_buf[ids]
        still = (torch.linalg.vector_norm(cmd[:, 0:2], dim=-1) < self.cfg.stand_still_lin) & \
                (cmd[:, 2].abs() < self.cfg.stand_still_ang)
        restart = ~still & self.standing[ids]
        phase = torch.where(still.unsqueeze(-1), torch.full_like(phase, math.pi), phase)
        phase = torch.where(restart.unsqueeze(-1), self.offsets.expand_as(phase), phase)
        self.phase[ids] = phase
        self.standing[ids] = still

    def _update_metrics(self) -> None:
        v = self.robot.data.root_link_lin_vel_b
        w = self.robot.data.root_link_ang_vel_b
        self.metrics["error_vel_xy"] = torch.linalg.vector_norm(self.command_buf[:, :2] - v[:, :2], dim=-1)
        self.metrics["error_wz"] = (self.command_buf[:, 2] - w[:, 2]).abs()


# ----------------------------------------------------------------------------- observations

class _Index:
    """Cached joint / body indices in contract order."""
    joints: dict[int, torch.Tensor] = {}
    bodies: dict[int, torch.Tensor] = {}


def contract_joint_ids(env) -> torch.Tensor:
    key = id(env)
    if key not in _Index.joints:
        robot = env.scene["robot"]
        ids, _ = robot.find_joints(JOINT_NAMES, preserve_order=True)
        _Index.joints[key] = torch.tensor(ids, device=env.device)
    return _Index.joints[key]


def wrist_body_ids(env) -> torch.Tensor:
    key = id(env)
    if key not in _Index.bodies:
        ids, _ = env.scene["robot"].find_bodies(WRIST_BODIES, preserve_order=True)
        _Index.bodies[key] = torch.tensor(ids, device=env.device)
    return _Index.bodies[key]


def proprio(env) -> dict[str, torch.Tensor]:
    """Unscaled contract terms from the env, joints in contract order."""
    robot = env.scene["robot"]
    ids = contract_joint_ids(env)
    return {
        "joint_pos_rel": robot.data.joint_pos[:, ids] - robot.data.default_joint_pos[:, ids],
        "joint_vel": robot.data.joint_vel[:, ids],
        "projected_gravity": robot.data.projected_gravity_b,
        "base_ang_vel": env.scene["robot/imu_ang_vel"].data,
        "last_action": env.action_manager.action,
    }


def student_frame(env, command_name: str = "handoff") -> torch.Tensor:
    """One 107-D frame in the contract's term order and scales."""
    p = proprio(env)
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


# ----------------------------------------------------------------------------- rewards (B.4)

def _cmd(env) -> torch.Tensor:
    return env.command_manager.get_command("handoff")


def track_hand_pos(env, std: float = 0.1) -> torch.Tensor:
    err = (wrist_pos_pelvis(env) - _cmd(env)[:, 4:10]).reshape(-1, 2, 3)
    return torch.exp(-err.square().sum(-1).sum(-1) / std**2)


def track_root_z(env) -> torch.Tensor:
    return torch.exp(-5.0 * (_cmd(env)[:, 3] - env.scene["robot"].data.root_link_pos_w[:, 2]).square())


def track_root_rotation(env) -> torch.Tensor:
    """Roll/pitch towards upright (the command holds no orientation): exp(-5 |g_xy|^2)."""
    return torch.exp(-5.0 * env.scene["robot"].data.projected_gravity_b[:, :2].square().sum(-1))


def track_lin_vel(env, std: float = 1.0) -> torch.Tensor:
    v = env.scene["robot"].data.root_link_lin_vel_b[:, :2]
    return torch.exp(-(_cmd(env)[:, :2] - v).square().sum(-1) / std**2)


def track_ang_vel(env, std: float = math.pi) -> torch.Tensor:
    w = env.scene["robot"].data.root_link_ang_vel_b[:, 2]
    return torch.exp(-(_cmd(env)[:, 2] - w).square() / std**2)


def ang_vel_xy_l2(env) -> torch.Tensor:
    return env.scene["robot"].data.root_link_ang_vel_b[:, :2].square().sum(-1)


# ----------------------------------------------------------------------------- config

def student_env_cfg(num_envs: int = 4096) -> ManagerBasedRlEnvCfg:
    from mjlab.asset_zoo.robots import G1_ACTION_SCALE
    from mjlab.tasks.velocity.config.g1.env_cfgs import unitree_g1_flat_env_cfg

    cfg = unitree_g1_flat_env_cfg()
    cfg.scene.num_envs = num_envs
    cfg.commands = {"handoff": HandoffCommandCfg()}
    cfg.actions = {"joint_pos": JointPositionActionCfg(entity_name="robot", actuator_names=JOINT_NAMES,
                                                       preserve_order=True, scale=G1_ACTION_SCALE,
                                                       use_default_offset=True)}
    cfg.observations = {
        "actor": ObservationGroupCfg(
            terms={"frame": ObservationTermCfg(func=student_frame, history_length=11, flatten_history_dim=True)},
            concatenate_terms=True, enable_corruption=False),
        "critic": ObservationGroupCfg(
            terms={"frame": ObservationTermCfg(func=student_frame), "extras": ObservationTermCfg(func=critic_extras)},
            concatenate_terms=True, enable_corruption=False),
    }
    cfg.rewards = {
        # Task (B.4)
        "tracking_hand_pos": RewardTermCfg(func=track_hand_pos, weight=6.0),
        "tracking_root_translation_z": RewardTermCfg(func=track_root_z, weight=1.0),
        "tracking_root_rotation": RewardTermCfg(func=track_root_rotation, weight=1.0),
        "tracking_root_linear_vel": RewardTermCfg(func=track_lin_vel, weight=1.0),
        "tracking_root_angular_vel": RewardTermCfg(func=track_ang_vel, weight=1.0),
        # Inherited TWIST2 regularisation (B.1 minus joint_limit / self_collisions)
        "alive": RewardTermCfg(func=envs_mdp.is_alive, weight=0.5),
        "dof_pos_limits": RewardTermCfg(func=envs_mdp.joint_pos_limits, weight=-5.0),
        "dof_vel": RewardTermCfg(func=envs_mdp.joint_vel_l2, weight=-1e-4),
        "dof_acc": RewardTermCfg(func=envs_mdp.joint_acc_l2, weight=-5e-8),
        "action_rate_l2": RewardTermCfg(func=envs_mdp.action_rate_l2, weight=-0.1),
        "ang_vel_xy": RewardTermCfg(func=ang_vel_xy_l2, weight=-0.01),
    }
    cfg.terminations = {
        "time_out": TerminationTermCfg(func=vel_mdp.time_out, time_out=True),
        "fell_over": TerminationTermCfg(func=vel_mdp.bad_orientation, params={"limit_angle": math.radians(70.0)}),
    }
    cfg.curriculum = {}
    cfg.metrics = {}
    return cfg
