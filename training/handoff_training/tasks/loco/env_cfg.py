"""The locomotion teacher task on mjlab (paper section 3.2, appendices A.2, B.2).

Built on mjlab's G1 flat velocity config, with:
  * command `twist`: mjlab's UniformVelocityCommand + a gait clock (contract gait period and
    offsets, stand-still freeze) giving the 4-D phase [sin phiL, cos phiL, sin phiR, cos phiR];
  * action: the 15-D body slice (legs + waist, contract order). The 14 arm joints are driven by
    motion samples blended in by a curriculum: arm target = default + b * m(t), b ramping 0 -> 1
    over `arm_ramp_steps` env steps. m(t) is synthetic until motion data is wired: per env,
    per arm joint, a sinusoid with random amplitude (<= `arm_amplitude` rad), frequency and phase,
    redrawn at every reset (`ArmMotionSource` is the hook for clip-based samples);
  * actor: one 86-D frame [projected gravity 3, base ang vel 3, twist 3, joint pos rel 29,
    joint vel 29, last action 15, gait phase 4], joint positions as the encoders read them (DR
    encoder bias included, as in the student env the teacher is queried from); critic: the frame
    (true joint positions) + base lin vel 3 + domain-randomisation parameters 99 (A.2's 95-D block +
    lag 1 + payloads 3, tasks/randomization.py) = 188;
  * domain randomisation (C.5, as the WBC teacher and student: `LocoTaskCfg.domain_rand`, off with
    `--no-dr`; the critic keeps its dr_params block at nominal values then);
  * rewards: the B.2 table (pose weight ramps -0.15 -> -0.5 with the same curriculum clock).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from mjlab.envs import ManagerBasedRlEnvCfg
from mjlab.envs import mdp as envs_mdp
from mjlab.envs.mdp.actions import JointPositionAction, JointPositionActionCfg
from mjlab.managers.curriculum_manager import CurriculumTermCfg
from mjlab.managers.observation_manager import ObservationGroupCfg, ObservationTermCfg
from mjlab.managers.reward_manager import RewardTermCfg
from mjlab.managers.termination_manager import TerminationTermCfg
from mjlab.tasks.velocity import mdp as vel_mdp
from mjlab.tasks.velocity.mdp import UniformVelocityCommandCfg
from mjlab.tasks.velocity.mdp.velocity_command import UniformVelocityCommand

from handoff_training.tasks.randomization import DomainRandCfg, apply_domain_randomization, dr_params
from handoff_training.tasks.student_env import _CONTRACT, JOINT_NAMES, contract_joint_ids

BODY_DOF = 15
FRAME_DIM = 3 + 3 + 3 + 29 + 29 + BODY_DOF + 4     # 86
FEET = ("left_ankle_roll_link", "right_ankle_roll_link")
KNEES = ("left_knee_link", "right_knee_link")


@dataclass(frozen=True)
class LocoTaskCfg:
    num_envs: int = 4096
    arm_ramp_steps: int = 2000 * 24
    arm_amplitude: float = 0.6
    arm_freq_hz: tuple[float, float] = (0.2, 1.2)
    pose_weight: tuple[float, float] = (-0.15, -0.5)
    stance_ratio: float = 0.6
    # C.5 randomisation + payloads; A.2 lists the DR parameters among the critic's extras
    domain_rand: DomainRandCfg = DomainRandCfg()


# ----------------------------------------------------------------------------- command + gait clock

@dataclass(kw_only=True)
class LocoCommandCfg(UniformVelocityCommandCfg):
    gait_period_s: float = float(_CONTRACT["gait"]["period_s"])
    gait_offsets: tuple[float, float] = tuple(_CONTRACT["gait"]["offsets"])
    stand_still_lin: float = float(_CONTRACT["gait"]["stand_still_lin"])
    stand_still_ang: float = float(_CONTRACT["gait"]["stand_still_ang"])

    def build(self, env) -> "LocoCommand":
        return LocoCommand(self, env)


class LocoCommand(UniformVelocityCommand):
    cfg: LocoCommandCfg

    def __init__(self, cfg: LocoCommandCfg, env) -> None:
        super().__init__(cfg, env)
        self.offsets = torch.tensor(cfg.gait_offsets, device=self.device)
        self.phase = self.offsets.repeat(self.num_envs, 1)
        self.standing_clock = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        self.phase_dt = 2.0 * math.pi * env.step_dt / cfg.gait_period_s

    def gait_features(self) -> torch.Tensor:
        s, c = torch.sin(self.phase), torch.cos(self.phase)
        return torch.stack([s[:, 0], c[:, 0], s[:, 1], c[:, 1]], -1)

    def reset(self, env_ids=None):
        ids = slice(None) if env_ids is None else env_ids
        self.phase[ids] = self.offsets
        self.standing_clock[ids] = False
        return super().reset(env_ids)

    def _update_command(self, env_ids) -> None:
        super()._update_command(env_ids)
        ids = slice(None) if env_ids is None else env_ids
        phase = torch.fmod(self.phase[ids] + self.phase_dt + math.pi, 2 * math.pi) - math.pi
        cmd = self.vel_command_b[ids]
        still = (torch.linalg.vector_norm(cmd[:, 0:2], dim=-1) < self.cfg.stand_still_lin) & \
                (cmd[:, 2].abs() < self.cfg.stand_still_ang)
        restart = ~still & self.standing_clock[ids]
        phase = torch.where(still.unsqueeze(-1), torch.full_like(phase, math.pi), phase)
        self.phase[ids] = torch.where(restart.unsqueeze(-1), self.offsets.expand_as(phase), phase)
        self.standing_clock[ids] = still

    def stance(self, ratio: float) -> torch.Tensor:
        """Expected contact per foot [N, 2]: stance while the phase is in the first `ratio` of the cycle."""
        frac = (self.phase + math.pi) / (2 * math.pi)
        return (frac < ratio) | self.standing_clock.unsqueeze(-1)


# ----------------------------------------------------------------------------- arm motion + action

class ArmMotionSource:
    """Synthetic arm motion samples: per env and joint, A sin(2 pi f t + phi)."""

    def __init__(self, num_envs: int, num_joints: int, amplitude: float, freq_hz: tuple[float, float], device) -> None:
        self.n, self.j, self.amp, self.freq, self.device = num_envs, num_joints, amplitude, freq_hz, device
        self.A = torch.zeros(num_envs, num_joints, device=device)
        self.f = torch.zeros_like(self.A)
        self.phi = torch.zeros_like(self.A)
        self.resample(torch.arange(num_envs, device=device))

    def resample(self, env_ids: torch.Tensor) -> None:
        k = len(env_ids)
        self.A[env_ids] = torch.rand(k, self.j, device=self.device) * self.amp
        self.f[env_ids] = self.freq[0] + torch.rand(k, self.j, device=self.device) * (self.freq[1] - self.freq[0])
        self.phi[env_ids] = torch.rand(k, self.j, device=self.device) * 2 * math.pi

    def offsets(self, t: torch.Tensor) -> torch.Tensor:
        return self.A * torch.sin(2 * math.pi * self.f * t.unsqueeze(-1) + self.phi)


@dataclass(kw_only=True)
class BodySliceActionCfg(JointPositionActionCfg):
    body_dof: int = BODY_DOF
    arm_ramp_steps: int = 2000 * 24
    arm_amplitude: float = 0.6
    arm_freq_hz: tuple[float, float] = (0.2, 1.2)

    def build(self, env) -> "BodySliceAction":
        return BodySliceAction(self, env)


class BodySliceAction(JointPositionAction):
    """Policy drives the first `body_dof` targets (raw action = 15-D); the arms follow motion samples."""

    def __init__(self, cfg: BodySliceActionCfg, env) -> None:
        super().__init__(cfg, env)
        self.body_dof = cfg.body_dof
        self._action_dim = cfg.body_dof
        self._raw_actions = torch.zeros(self.num_envs, cfg.body_dof, device=self.device)
        self.arms = ArmMotionSource(self.num_envs, self._num_targets - cfg.body_dof, cfg.arm_amplitude,
                                    cfg.arm_freq_hz, self.device)

    def blend(self) -> float:
        return min(1.0, self._env.common_step_counter / max(1, self.cfg.arm_ramp_steps))

    def process_actions(self, actions: torch.Tensor) -> None:
        self._raw_actions[:] = actions
        scale = self._scale if isinstance(self._scale, float) else self._scale[:, :self.body_dof]
        body = actions * scale + self._offset[:, :self.body_dof]
        t = self._env.episode_length_buf.float() * self._env.step_dt
        arms = self._offset[:, self.body_dof:] + self.blend() * self.arms.offsets(t)
        self._processed_actions = torch.cat([body, arms], -1)

    def reset(self, env_ids=None) -> None:
        super().reset(env_ids)
        ids = torch.arange(self.num_envs, device=self.device) if env_ids is None else env_ids
        self.arms.resample(ids)


# ----------------------------------------------------------------------------- observations

def loco_frame(env, biased: bool = True) -> torch.Tensor:
    """Joint positions as the encoders read them (mjlab's position action subtracts the DR bias
    from the targets, and distillation feeds the student env's biased readings); `biased=False`:
    the true positions, for the critic (the bias is in its dr_params)."""
    robot = env.scene["robot"]
    ids = contract_joint_ids(env)
    cmd: LocoCommand = env.command_manager.get_term("twist")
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


# ----------------------------------------------------------------------------- rewards (B.2)

class _Ids:
    cache: dict[tuple[int, tuple], torch.Tensor] = {}


def _bodies(env, names) -> torch.Tensor:
    key = (id(env), names)
    if key not in _Ids.cache:
        _Ids.cache[key] = torch.tensor(env.scene["robot"].find_bodies(names, preserve_order=True)[0], device=env.device)
    return _Ids.cache[key]


def _vel_norm(env) -> torch.Tensor:
    return torch.linalg.vector_norm(env.command_manager.get_command("twist"), dim=-1)


def _body_dev(env) -> torch.Tensor:
    robot = env.scene["robot"]
    ids = contract_joint_ids(env)[:BODY_DOF]
    return robot.data.joint_pos[:, ids] - robot.data.default_joint_pos[:, ids]


def pose_penalty(env, std_standing: float = 0.1, std_walking: float = 0.3) -> torch.Tensor:
    """Body-joint deviation from default, mean((dq / sigma)^2), sigma by gait (standing vs walking)."""
    std = torch.where(_vel_norm(env) < 0.1, std_standing, std_walking).unsqueeze(-1)
    return (_body_dev(env) / std).square().mean(-1)


def stand_pose(env) -> torch.Tensor:
    return _body_dev(env).abs().sum(-1) * (_vel_norm(env) < 0.1).float()


def _contact(env) -> torch.Tensor:
    return env.scene["feet_ground_contact"].data.found > 0       # [N, 2]


def flat_foot(env) -> torch.Tensor:
    """Foot tilt on contact: squared tangential component of gravity in each foot frame."""
    from mjlab.utils.lab_api.math import quat_apply_inverse
    q = env.scene["robot"].data.body_link_quat_w[:, _bodies(env, FEET)]      # [N, 2, 4]
    g = torch.tensor([0.0, 0.0, -1.0], device=env.device).expand(q.shape[0], 2, 3)
    g_b = quat_apply_inverse(q.reshape(-1, 4), g.reshape(-1, 3)).reshape(-1, 2, 3)
    return (g_b[..., :2].square().sum(-1) * _contact(env).float()).sum(-1)


def gait_phase_contact(env, stance_ratio: float = 0.6) -> torch.Tensor:
    """Fraction of feet whose contact matches the gait phase's expected stance."""
    cmd: LocoCommand = env.command_manager.get_term("twist")
    return (cmd.stance(stance_ratio) == _contact(env)).float().mean(-1)


def _lateral_band(env, names, lo: float, hi: float) -> torch.Tensor:
    """B.2 lists these as penalties with positive weight: taken as a bounded reward
    exp(-20 d), d = distance of the pelvis-frame lateral separation outside [lo, hi] (1 inside)."""
    from mjlab.utils.lab_api.math import quat_apply_inverse
    robot = env.scene["robot"]
    p = robot.data.body_link_pos_w[:, _bodies(env, names)]
    rel = quat_apply_inverse(robot.data.root_link_quat_w, p[:, 0] - p[:, 1])
    d = (lo - rel[:, 1].abs()).clamp_min(0) + (rel[:, 1].abs() - hi).clamp_min(0)
    return torch.exp(-20.0 * d)


def feet_distance_lateral(env, lo: float = 0.2, hi: float = 0.35) -> torch.Tensor:
    return _lateral_band(env, FEET, lo, hi)


def knee_distance_lateral(env, lo: float = 0.2, hi: float = 0.35) -> torch.Tensor:
    return _lateral_band(env, KNEES, lo, hi)


def pose_weight_ramp(env, env_ids, term_name: str, start: float, end: float, num_steps: int):
    w = start + (end - start) * min(1.0, env.common_step_counter / max(1, num_steps))
    env.reward_manager.get_term_cfg(term_name).weight = w
    return torch.tensor(w)


B2_WEIGHTS: dict[str, float] = {
    "lin_vel_tracking": 1.0, "ang_vel_tracking": 1.0, "pose": -0.15, "foot_clearance": -6.0,
    "foot_swing_height": -0.75, "stand_pose": -5.0, "flat_foot": -0.5, "gait_phase_contact": 0.5,
    "feet_distance_lateral": 0.5, "knee_distance_lateral": 1.0, "foot_slip": -0.25, "action_rate_l2": -0.01,
    "joint_acc_l2": -2.5e-7, "joint_pos_limits": -10.0, "self_collisions": -10.0, "termination_penalty": -200.0,
}


def loco_env_cfg(task: LocoTaskCfg = LocoTaskCfg()) -> ManagerBasedRlEnvCfg:
    from mjlab.asset_zoo.robots import G1_ACTION_SCALE
    from mjlab.tasks.velocity.config.g1.env_cfgs import unitree_g1_flat_env_cfg

    cfg = unitree_g1_flat_env_cfg()
    cfg.scene.num_envs = task.num_envs
    cfg.commands = {"twist": LocoCommandCfg(
        entity_name="robot", resampling_time_range=(3.0, 8.0), rel_standing_envs=0.1, heading_command=False,
        ranges=UniformVelocityCommandCfg.Ranges(lin_vel_x=(-1.0, 1.0), lin_vel_y=(-0.5, 0.5), ang_vel_z=(-1.0, 1.0)))}
    cfg.actions = {"joint_pos": BodySliceActionCfg(
        entity_name="robot", actuator_names=JOINT_NAMES, preserve_order=True, scale=G1_ACTION_SCALE,
        use_default_offset=True, arm_ramp_steps=task.arm_ramp_steps, arm_amplitude=task.arm_amplitude,
        arm_freq_hz=task.arm_freq_hz)}
    cfg.observations = {
        "actor": ObservationGroupCfg(terms={"frame": ObservationTermCfg(func=loco_frame)},
                                     concatenate_terms=True, enable_corruption=False),
        "critic": ObservationGroupCfg(terms={
            "frame": ObservationTermCfg(func=loco_frame, params={"biased": False}),
            "base_lin_vel": ObservationTermCfg(func=base_lin_vel),
            "dr_params": ObservationTermCfg(func=dr_params, params={"cfg": task.domain_rand})},
            concatenate_terms=True, enable_corruption=False),
    }
    r, w = cfg.rewards, B2_WEIGHTS
    clearance, swing, slip, selfc = r["foot_clearance"], r["foot_swing_height"], r["foot_slip"], r["self_collisions"]
    clearance.params["target_height"] = 0.05
    swing.params["target_height"] = 0.08
    cfg.rewards = {
        "lin_vel_tracking": RewardTermCfg(func=vel_mdp.track_linear_velocity, weight=w["lin_vel_tracking"],
                                          params={"command_name": "twist", "std": 1.0}),
        "ang_vel_tracking": RewardTermCfg(func=vel_mdp.track_angular_velocity, weight=w["ang_vel_tracking"],
                                          params={"command_name": "twist", "std": math.pi}),
        "pose": RewardTermCfg(func=pose_penalty, weight=task.pose_weight[0]),
        "foot_clearance": RewardTermCfg(func=clearance.func, weight=w["foot_clearance"], params=clearance.params),
        "foot_swing_height": RewardTermCfg(func=swing.func, weight=w["foot_swing_height"], params=swing.params),
        "stand_pose": RewardTermCfg(func=stand_pose, weight=w["stand_pose"]),
        "flat_foot": RewardTermCfg(func=flat_foot, weight=w["flat_foot"]),
        "gait_phase_contact": RewardTermCfg(func=gait_phase_contact, weight=w["gait_phase_contact"],
                                            params={"stance_ratio": task.stance_ratio}),
        "feet_distance_lateral": RewardTermCfg(func=feet_distance_lateral, weight=w["feet_distance_lateral"]),
        "knee_distance_lateral": RewardTermCfg(func=knee_distance_lateral, weight=w["knee_distance_lateral"]),
        "foot_slip": RewardTermCfg(func=slip.func, weight=w["foot_slip"], params=slip.params),
        "action_rate_l2": RewardTermCfg(func=envs_mdp.action_rate_l2, weight=w["action_rate_l2"]),
        "joint_acc_l2": RewardTermCfg(func=envs_mdp.joint_acc_l2, weight=w["joint_acc_l2"]),
        "joint_pos_limits": RewardTermCfg(func=envs_mdp.joint_pos_limits, weight=w["joint_pos_limits"]),
        "self_collisions": RewardTermCfg(func=selfc.func, weight=w["self_collisions"], params=selfc.params),
        "termination_penalty": RewardTermCfg(func=envs_mdp.is_terminated, weight=w["termination_penalty"]),
    }
    cfg.terminations = {
        "time_out": TerminationTermCfg(func=vel_mdp.time_out, time_out=True),
        "fell_over": TerminationTermCfg(func=vel_mdp.bad_orientation, params={"limit_angle": math.radians(70.0)}),
    }
    cfg.curriculum = {"pose_weight": CurriculumTermCfg(func=pose_weight_ramp, params={
        "term_name": "pose", "start": task.pose_weight[0], "end": task.pose_weight[1],
        "num_steps": task.arm_ramp_steps})}
    cfg.metrics = {}
    # Replaces the velocity task's friction / encoder-bias / CoM events by ours (off: none), adds
    # the payloads and, with a lag, mjlab's actuator delay buffers; keeps its resets and pushes.
    apply_domain_randomization(cfg, task.domain_rand)
    return cfg
