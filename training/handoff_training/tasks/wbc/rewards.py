"""The WBC motion-tracking teacher (paper section 3.1, appendices A.1, B.1, C.5), 29 DoF.

Task: track CoP-filtered canonical clips (handoff_tools.motion, mjlab npz; synthetic squat /
reach / squat_reach clips when no dataset is given) with reference-state initialisation; an
episode ends at the clip's end, on a fall, or on a large root-height error.

Asymmetric actor-critic:
  actor frame (127) = joint_pos_rel 29 | 0.05 joint_vel 29 | IMU roll, pitch 2 | 0.25 base ang vel 3 |
                      last action 29 | ref root vxy (ref heading frame) 2 | ref root z 1 |
                      ref root roll, pitch 2 | ref yaw rate 1 | ref joint angles 29
  actor obs   = 11 frames of it (frame_major, oldest first); the actor encodes all 11 with a 1-D
                temporal conv into a 64-D latent and adds the current frame's 35 reference terms
                (root terms + 29 ref joint angles) -> (512, 256, 128) ELU -> 29.
  critic obs  = current frame (true joint positions; the actor's are encoder-biased) | base lin vel 3 |
                ref root pose 7 (env frame) | ref key bodies 9x3 (body frame) |
                domain-randomisation parameters 99 (tasks/randomization.py).
Rewards: the B.1 table (`WBC_REWARD_WEIGHTS`), plus the B.5 stability stack when
`WbcTaskCfg.stability.enabled`.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from handoff_training.rewards.stability import StabilityCfg, add_stability_rewards, joint_torque_limits
from handoff_training.tasks.randomization import DomainRandCfg, apply_domain_randomization, dr_params

KEY_BODIES = ("left_wrist_yaw_link", "right_wrist_yaw_link", "left_knee_link", "right_knee_link",
              "left_ankle_roll_link", "right_ankle_roll_link", "left_elbow_link", "right_elbow_link", "torso_link")
ANKLE_JOINT_RE = r".*_ankle_.*_joint"
FRAME_DIM = 127
REF_OFFSET = 92          # reference block [92:127] of a frame
REF_DIM = 35

# Appendix B.1, exactly as in the paper.
WBC_REWARD_WEIGHTS: dict[str, float] = {
    "tracking_joint_dof": 2.0, "tracking_joint_vel": 0.2, "tracking_root_translation_z": 1.0,
    "tracking_root_rotation": 1.0, "tracking_root_linear_vel": 1.0, "tracking_root_angular_vel": 1.0,
    "tracking_keybody_pos": 2.0, "tracking_keybody_pos_global": 2.0,
    "alive": 0.5, "feet_slip": -0.1, "feet_contact_forces": -5e-4, "feet_stumble": -1.25,
    "dof_pos_limits": -5.0, "dof_torque_limits": -1.0, "dof_vel": -1e-4, "dof_acc": -5e-8,
    "action_rate_l2": -0.1, "joint_limit": -10.0, "self_collisions": -10.0, "feet_air_time": 5.0,
    "ang_vel_xy": -0.01, "ankle_dof_acc": -1e-7, "ankle_dof_vel": -2e-4,
}


@dataclass(frozen=True)
class WbcTaskCfg:
    clips: tuple[str, ...] = ()            # npz files or folders of npz; () = synthetic clips
    synth_kinds: tuple[str, ...] = ("squat", "reach", "squat_reach")
    cop_filter: bool = True                # paper C.1 filter on every clip before training
    history_length: int = 11
    stability: StabilityCfg = StabilityCfg()
    domain_rand: DomainRandCfg = DomainRandCfg()
    reward_weights: dict = field(default_factory=lambda: dict(WBC_REWARD_WEIGHTS))
    joint_weights: dict = field(default_factory=dict)   # w_i of the joint kernels (regex -> w), default 1
    termination_height_error: float = 0.25
    air_time_target_s: float = 0.5


# ----------------------------------------------------------------------------- motion data

def _cache_dir() -> Path:
    return Path(os.environ.get("HANDOFF_CACHE", Path.home() / ".cache" / "handoff")) / "wbc_clips"


def load_clips(cfg: WbcTaskCfg):
    """Canonical clips, CoP-filtered per cfg; synthetic clips are generated once and cached."""
    from handoff_tools.motion.clip import load_npz, save_npz

    def cop(clip):
        if not cfg.cop_filter:
            return clip
        from handoff_tools.motion.cop_filter import CopFilter
        return CopFilter().filter_clip(clip)[0]

    if cfg.clips:
        paths = []
        for p in map(Path, cfg.clips):
            paths += sorted(p.glob("*.npz")) if p.is_dir() else [p]
        if not paths:
            raise FileNotFoundError(f"no npz clips in {cfg.clips}")
        return [cop(load_npz(p)) for p in paths]
    from handoff_tools.motion.synth import synth

    out = []
    for kind in cfg.synth_kinds:
        path = _cache_dir() / f"synth_{kind}{'_cop' if cfg.cop_filter else ''}.npz"
        if path.is_file():
            out.append(load_npz(path))
            continue
        clip = cop(synth(kind))
        save_npz(clip, path)
        out.append(clip)
    return out


class MotionLibrary:
    """All clips' frames concatenated on the device; (clip, frame) -> global frame index."""

    def __init__(self, clips, device: str) -> None:
        self.fps = float(clips[0].fps)
        if any(abs(c.fps - self.fps) > 1e-6 for c in clips):
            raise ValueError("all clips must share one fps")
        cat = lambda f: torch.tensor(np.concatenate([getattr(c, f) for c in clips]), dtype=torch.float32,
                                     device=device)
        self.joint_pos, self.joint_vel = cat("joint_pos"), cat("joint_vel")
        self.body_pos, self.body_quat = cat("body_pos_w"), cat("body_quat_w")
        self.body_lin_vel, self.body_ang_vel = cat("body_lin_vel_w"), cat("body_ang_vel_w")
        lengths = [c.num_frames for c in clips]
        self.length = torch.tensor(lengths, device=device)
        self.start = torch.tensor(np.concatenate([[0], np.cumsum(lengths)[:-1]]), device=device)
        self.num_clips = len(clips)


# ----------------------------------------------------------------------------- command (reference)

def _command_base():
    from mjlab.managers.command_manager import CommandTerm, CommandTermCfg
    return CommandTerm, CommandTermCfg


CommandTerm, CommandTermCfg = _command_base()


@dataclass(kw_only=True)
class MotionReferenceCfg(CommandTermCfg):
    entity_name: str = "robot"
    resampling_time_range: tuple[float, float] = (1e9, 1e9)    # only at reset
    task: WbcTaskCfg = field(default_factory=WbcTaskCfg)
    key_bodies: tuple[str, ...] = KEY_BODIES
    # WBC task: a reset starts the robot in the clip's state and the episode ends with the clip.
    # A reference played inside another task (the student's, for the WBC teacher during
    # distillation) leaves the robot alone and replaces a finished clip by a new one.
    reference_state_init: bool = True
    resample_at_end: bool = False

    def build(self, env) -> "MotionReference":
        return MotionReference(self, env)


class MotionReference(CommandTerm):
    """Per-env clip playback; reset = random clip, random start frame, reference-state init."""
    cfg: MotionReferenceCfg

    def __init__(self, cfg: MotionReferenceCfg, env) -> None:
        super().__init__(cfg, env)
        self.robot = env.scene[cfg.entity_name]
        self.lib = MotionLibrary(load_clips(cfg.task), self.device)
        n = self.num_envs
        self.clip = torch.zeros(n, dtype=torch.long, device=self.device)
        self.t = torch.zeros(n, dtype=torch.float32, device=self.device)    # frames since clip start
        self.offset = torch.zeros(n, 3, device=self.device)                  # clip -> world xy shift
        self.key_ids = torch.tensor(self.robot.find_bodies(cfg.key_bodies, preserve_order=True)[0],
                                    device=self.device)
        self.frames_per_step = env.step_dt * self.lib.fps
        self.metrics["error_joint_pos"] = torch.zeros(n, device=self.device)
        self.metrics["error_root_z"] = torch.zeros(n, device=self.device)

    # -- frame access
    @property
    def frame(self) -> torch.Tensor:
        k = torch.minimum(self.t.long(), self.lib.length[self.clip] - 1)
        return self.lib.start[self.clip] + k

    @property
    def finished(self) -> torch.Tensor:
        return self.t.long() >= self.lib.length[self.clip] - 1

    @property
    def command(self) -> torch.Tensor:
        return self.joint_pos

    @property
    def joint_pos(self):
        return self.lib.joint_pos[self.frame]

    @property
    def joint_vel(self):
        return self.lib.joint_vel[self.frame]

    @property
    def body_pos_w(self):
        return self.lib.body_pos[self.frame] + self.offset.unsqueeze(1)

    @property
    def root_pos_w(self):
        return self.lib.body_pos[self.frame, 0] + self.offset

    @property
    def root_quat_w(self):
        return self.lib.body_quat[self.frame, 0]

    @property
    def root_lin_vel_w(self):
        return self.lib.body_lin_vel[self.frame, 0]

    @property
    def root_ang_vel_w(self):
        return self.lib.body_ang_vel[self.frame, 0]

    # -- lifecycle
    def _pick(self, env_ids: torch.Tensor) -> torch.Tensor:
        """Random clip and start frame for env_ids, clip xy shifted onto the env origin; the global
        start frame index."""
        k = len(env_ids)
        self.clip[env_ids] = torch.randint(0, self.lib.num_clips, (k,), device=self.device)
        span = (self.lib.length[self.clip[env_ids]] - 2).clamp_min(1).float()
        self.t[env_ids] = torch.floor(torch.rand(k, device=self.device) * span)
        f = self.lib.start[self.clip[env_ids]] + self.t[env_ids].long()
        origin = self._env.scene.env_origins[env_ids]
        off = torch.zeros(k, 3, device=self.device)
        off[:, :2] = origin[:, :2] - self.lib.body_pos[f, 0, :2]
        off[:, 2] = origin[:, 2]
        self.offset[env_ids] = off
        return f

    def _resample_command(self, env_ids: torch.Tensor) -> None:
        k = len(env_ids)
        if k == 0:
            return
        f = self._pick(env_ids)
        if not self.cfg.reference_state_init:
            return
        off = self.offset[env_ids]
        lim = self.robot.data.soft_joint_pos_limits[env_ids]
        jp = torch.clip(self.lib.joint_pos[f], lim[..., 0], lim[..., 1])
        self.robot.write_joint_state_to_sim(jp, self.lib.joint_vel[f], env_ids=env_ids)
        root = torch.cat([self.lib.body_pos[f, 0] + off, self.lib.body_quat[f, 0], self.lib.body_lin_vel[f, 0],
                          self.lib.body_ang_vel[f, 0]], -1)
        self.robot.write_root_state_to_sim(root, env_ids=env_ids)
        self.robot.reset(env_ids=env_ids)

    def _update_command(self, env_ids=None) -> None:
        ids = slice(None) if env_ids is None else env_ids    # the reset path advances only its envs
        self.t[ids] += self.frames_per_step
        if self.cfg.resample_at_end:
            done = self.finished.nonzero().flatten()
            if len(done):
                self._pick(done)

    def _update_metrics(self) -> None:
        self.metrics["error_joint_pos"] = (self.joint_pos - self.robot.data.joint_pos).abs().mean(-1)
        self.metrics["error_root_z"] = (self.root_pos_w[:, 2] - self.robot.data.root_link_pos_w[:, 2]).abs()


def _ref(env) -> MotionReference:
    return env.command_manager.get_term("motion")


# ----------------------------------------------------------------------------- observations

def _roll_pitch(quat_wxyz: torch.Tensor) -> torch.Tensor:
    w, x, y, z = quat_wxyz.unbind(-1)
    roll = torch.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = torch.asin((2 * (w * y - z * x)).clamp(-1, 1))
    return torch.stack([roll, pitch], -1)


def _yaw_quat(quat_wxyz: torch.Tensor) -> torch.Tensor:
    w, x, y, z = quat_wxyz.unbind(-1)
    yaw = torch.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return torch.stack([torch.cos(yaw / 2), torch.zeros_like(yaw), torch.zeros_like(yaw), torch.sin(yaw / 2)], -1)


def reference_terms(ref: MotionReference) -> torch.Tensor:
    """[N, 35] = ref root vxy (ref heading frame) 2 | z 1 | roll, pitch 2 | yaw rate (body) 1 | joints 29."""
    from mjlab.utils.lab_api.math import quat_apply_inverse

    q = ref.root_quat_w
    v_h = quat_apply_inverse(_yaw_quat(q), ref.root_lin_vel_w)[:, :2]
    w_b = quat_apply_inverse(q, ref.root_ang_vel_w)[:, 2:3]
    z = (ref.root_pos_w[:, 2] - ref.offset[:, 2]).unsqueeze(-1)
    return torch.cat([v_h, z, _roll_pitch(q), w_b, ref.joint_pos], -1)


def wbc_frame(env, biased: bool = True) -> torch.Tensor:
    """Joint positions as the encoders read them (DR encoder bias included: mjlab's position
    action subtracts the bias from the targets, so the actor must see it too); the critic's
    frame uses the true positions (`biased=False`), the bias being in its dr_params."""
    robot = env.scene["robot"]
    d = robot.data
    q = d.joint_pos_biased if biased else d.joint_pos
    return torch.cat([q - d.default_joint_pos, 0.05 * d.joint_vel, _roll_pitch(d.root_link_quat_w),
                      0.25 * env.scene["robot/imu_ang_vel"].data, env.action_manager.action,
                      reference_terms(_ref(env))], -1)


def ref_key_body_pos_b(env) -> torch.Tensor:
    """Reference key-body positions in the (reference) root frame, 9 x 3."""
    from mjlab.utils.lab_api.math import quat_apply_inverse

    ref = _ref(env)
    rel = ref.body_pos_w[:, ref.key_ids] - ref.root_pos_w.unsqueeze(1)
    q = ref.root_quat_w.unsqueeze(1).expand(-1, rel.shape[1], -1)
    return quat_apply_inverse(q, rel).reshape(env.num_envs, -1)


def wbc_critic_extras(env, dr_cfg: DomainRandCfg = DomainRandCfg()) -> torch.Tensor:
    robot = env.scene["robot"]
    ref = _ref(env)
    root_pose = torch.cat([ref.root_pos_w - env.scene.env_origins, ref.root_quat_w], -1)
    return torch.cat([robot.data.root_link_lin_vel_b, root_pose, ref_key_body_pos_b(env), dr_params(env, dr_cfg)], -1)


# ----------------------------------------------------------------------------- rewards (B.1)

class _Cache:
    weights: dict[int, torch.Tensor] = {}
    ankles: dict[int, torch.Tensor] = {}
    tau: dict[int, torch.Tensor] = {}


def _joint_w(env, cfg: WbcTaskCfg) -> torch.Tensor:
    import re
    key = id(env)
    if key not in _Cache.weights:
        names = env.scene["robot"].joint_names
        w = [next((v for pat, v in cfg.joint_weights.items() if re.fullmatch(pat, n)), 1.0) for n in names]
        _Cache.weights[key] = torch.tensor(w, device=env.device)
    return _Cache.weights[key]


def tracking_joint_dof(env, cfg: WbcTaskCfg = WbcTaskCfg()):
    w = _joint_w(env, cfg)
    err = _ref(env).joint_pos - env.scene["robot"].data.joint_pos
    return torch.exp(-0.15 * (w.square() * err.square()).sum(-1))


def tracking_joint_vel(env, cfg: WbcTaskCfg = WbcTaskCfg()):
    w = _joint_w(env, cfg)
    err = _ref(env).joint_vel - env.scene["robot"].data.joint_vel
    return torch.exp(-0.01 * (w.square() * err.square()).sum(-1))


def tracking_root_translation_z(env):
    return torch.exp(-5.0 * (_ref(env).root_pos_w[:, 2] - env.scene["robot"].data.root_link_pos_w[:, 2]).square())


def quat_error_vec(q_ref: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """Rotation-vector of q_ref * conj(q) (roll/pitch/yaw error), [N, 3]."""
    from mjlab.utils.lab_api.math import quat_conjugate, quat_mul
    e = quat_mul(q_ref, quat_conjugate(q))
    e = torch.where(e[:, :1] < 0, -e, e)
    s = torch.linalg.vector_norm(e[:, 1:], dim=-1, keepdim=True)
    angle = 2 * torch.atan2(s, e[:, :1])
    return e[:, 1:] * angle / s.clamp_min(1e-8)


def tracking_root_rotation(env):
    err = quat_error_vec(_ref(env).root_quat_w, env.scene["robot"].data.root_link_quat_w)
    return torch.exp(-5.0 * err.square().sum(-1))


def tracking_root_linear_vel(env, sigma: float = 1.0):
    err = _ref(env).root_lin_vel_w - env.scene["robot"].data.root_link_lin_vel_w
    return torch.exp(-err.square().sum(-1) / sigma**2)


def tracking_root_angular_vel(env, sigma: float = math.pi):
    err = _ref(env).root_ang_vel_w - env.scene["robot"].data.root_link_ang_vel_w
    return torch.exp(-err.square().sum(-1) / sigma**2)


def tracking_keybody_pos(env):
    from mjlab.utils.lab_api.math import quat_apply_inverse
    robot = env.scene["robot"]
    ref = _ref(env)
    rel = robot.data.body_link_pos_w[:, ref.key_ids] - robot.data.root_link_pos_w.unsqueeze(1)
    q = robot.data.root_link_quat_w.unsqueeze(1).expand(-1, rel.shape[1], -1)
    mine = quat_apply_inverse(q, rel).reshape(env.num_envs, -1)
    return torch.exp(-10.0 * (ref_key_body_pos_b(env) - mine).square().sum(-1))


def tracking_keybody_pos_global(env):
    robot = env.scene["robot"]
    ref = _ref(env)
    err = ref.body_pos_w[:, ref.key_ids] - robot.data.body_link_pos_w[:, ref.key_ids]
    return torch.exp(-10.0 * err.square().sum(-1).sum(-1))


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
    key = id(env)
    if key not in _Cache.tau:
        _Cache.tau[key] = joint_torque_limits(env)
    robot = env.scene["robot"]
    tau = robot.data.data.qfrc_actuator[:, robot.indexing.joint_v_adr.long()]
    return (tau.abs() - frac * _Cache.tau[key]).clamp_min(0).sum(-1)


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


def feet_air_time(env, target: float = 0.5):
    """Swing-time bonus at touchdown, gated on the reference moving (no bonus for stepping in place)."""
    moving = torch.linalg.vector_norm(_ref(env).root_lin_vel_w[:, :2], dim=-1) > 0.1
    return air_time_bonus(env, target) * moving.float()


def ang_vel_xy(env):
    return env.scene["robot"].data.root_link_ang_vel_b[:, :2].square().sum(-1)


def _ankle_ids(env):
    key = id(env)
    if key not in _Cache.ankles:
        _Cache.ankles[key] = torch.tensor(env.scene["robot"].find_joints(ANKLE_JOINT_RE)[0], device=env.device)
    return _Cache.ankles[key]


def ankle_dof_acc(env):
    return env.scene["robot"].data.joint_acc[:, _ankle_ids(env)].square().sum(-1)


def ankle_dof_vel(env):
    return env.scene["robot"].data.joint_vel[:, _ankle_ids(env)].square().sum(-1)


def motion_end(env):
    return _ref(env).finished


def root_height_error(env, limit: float = 0.25):
    return (_ref(env).root_pos_w[:, 2] - env.scene["robot"].data.root_link_pos_w[:, 2]).abs() > limit


def wbc_reward_terms(cfg: WbcTaskCfg) -> dict:
    from mjlab.envs import mdp as envs_mdp
    from mjlab.managers.reward_manager import RewardTermCfg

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


# ----------------------------------------------------------------------------- env cfg

def wbc_env_cfg(num_envs: int = 4096, task: WbcTaskCfg = WbcTaskCfg()):
    from mjlab.asset_zoo.robots import G1_ACTION_SCALE
    from mjlab.envs.mdp.actions import JointPositionActionCfg
    from mjlab.managers.observation_manager import ObservationGroupCfg, ObservationTermCfg
    from mjlab.managers.termination_manager import TerminationTermCfg
    from mjlab.tasks.velocity import mdp as vel_mdp
    from mjlab.tasks.velocity.config.g1.env_cfgs import unitree_g1_flat_env_cfg

    from handoff_training.tasks.student_env import JOINT_NAMES

    cfg = unitree_g1_flat_env_cfg()
    cfg.scene.num_envs = num_envs
    cfg.commands = {"motion": MotionReferenceCfg(task=task)}
    cfg.actions = {"joint_pos": JointPositionActionCfg(entity_name="robot", actuator_names=JOINT_NAMES,
                                                       preserve_order=True, scale=G1_ACTION_SCALE,
                                                       use_default_offset=True)}
    cfg.observations = {
        "actor": ObservationGroupCfg(
            terms={"frame": ObservationTermCfg(func=wbc_frame, history_length=task.history_length,
                                               flatten_history_dim=True)},
            concatenate_terms=True, enable_corruption=False),
        "critic": ObservationGroupCfg(
            terms={"frame": ObservationTermCfg(func=wbc_frame, params={"biased": False}),
                   "extras": ObservationTermCfg(func=wbc_critic_extras, params={"dr_cfg": task.domain_rand})},
            concatenate_terms=True, enable_corruption=False),
    }
    # reference-state init replaces the velocity task's random root / joint reset
    for k in ("reset_base", "reset_robot_joints"):
        cfg.events.pop(k, None)
    apply_domain_randomization(cfg, task.domain_rand)
    cfg.rewards = wbc_reward_terms(task)
    if task.stability.enabled:
        add_stability_rewards(cfg, task.stability)
    cfg.terminations = {
        "time_out": TerminationTermCfg(func=vel_mdp.time_out, time_out=True),
        "motion_end": TerminationTermCfg(func=motion_end, time_out=True),
        "fell_over": TerminationTermCfg(func=vel_mdp.bad_orientation, params={"limit_angle": math.radians(70.0)}),
        "root_height": TerminationTermCfg(func=root_height_error, params={"limit": task.termination_height_error}),
    }
    cfg.curriculum = {}
    cfg.metrics = {}
    return cfg


# ----------------------------------------------------------------------------- actor

@dataclass(frozen=True)
class WbcActorCfg:
    num_actions: int = 29
    history_length: int = 11
    frame_dim: int = FRAME_DIM
    ref_offset: int = REF_OFFSET
    ref_dim: int = REF_DIM
    history_latent: int = 64
    conv_channels: int = 64
    hidden: tuple[int, ...] = (512, 256, 128)
    init_std: float = 1.0

    @property
    def obs_dim(self) -> int:
        return self.history_length * self.frame_dim


class WbcActor(nn.Module):
    """11-frame history -> temporal conv -> 64-D z; [z, current ref terms] -> (512, 256, 128) ELU -> 29."""

    def __init__(self, cfg: WbcActorCfg = WbcActorCfg()) -> None:
        from handoff_training.models.student import RunningNormalizer, TemporalConvEncoder, mlp

        super().__init__()
        self.cfg = cfg
        self.normalizer = RunningNormalizer(cfg.frame_dim)
        self.history_encoder = TemporalConvEncoder(cfg.frame_dim, cfg.history_length, cfg.conv_channels,
                                                   cfg.history_latent)
        self.net = mlp([cfg.history_latent + cfg.ref_dim, *cfg.hidden, cfg.num_actions], act=nn.ELU, last_act=False)
        self.log_std = nn.Parameter(torch.full((cfg.num_actions,), math.log(cfg.init_std)))

    def frames(self, obs):
        return obs.reshape(obs.shape[0], self.cfg.history_length, self.cfg.frame_dim)

    def update_normalization(self, obs) -> None:
        self.normalizer.update(self.frames(obs))

    def forward(self, obs):
        f = self.normalizer(self.frames(obs))
        z = self.history_encoder(f)
        ref = f[:, -1, self.cfg.ref_offset:self.cfg.ref_offset + self.cfg.ref_dim]
        return self.net(torch.cat([z, ref], -1))

    def forward_all(self, obs):
        """Trainer interface: (mean, gate [N, 1] = 1, None) - a single expert."""
        mu = self.forward(obs)
        return mu, torch.ones(mu.shape[0], 1, device=mu.device), None

    @property
    def std(self):
        return self.log_std.exp()


# ----------------------------------------------------------------------------- trainer

def _teacher_distillation_cfg():
    from handoff_training.distill.loss import DistillationCfg
    return DistillationCfg(experts=("wbc",), load_balance_experts=("wbc",), routing_expert=None,
                           load_balance_coef=0.0, routing_coef=0.0)


def make_wbc_trainer(cfg, out, device: str = "cpu", resume: bool = False, task: WbcTaskCfg | None = None,
                     env=None):
    """PPO (appendix C.5) on the WBC task: the student Trainer's loop with the WBC actor and no KL.
    `env`: an already built RslRlVecEnvWrapper of the WBC env (mjlab's train script); None builds it."""
    from handoff_training.distill.loss import DistillationLoss
    from handoff_training.models.student import Critic
    from handoff_training.rl.trainer import Trainer

    class WbcTrainer(Trainer):
        def __init__(self) -> None:   # noqa: D401 - builds what Trainer.rollout/update/learn use
            from mjlab.envs import ManagerBasedRlEnv
            from mjlab.rl import RslRlVecEnvWrapper
            from torch.utils.tensorboard import SummaryWriter

            from handoff_training.rl import distributed
            self.dist, dev = distributed.init_from_env(device)   # one process per GPU (rl/distributed.py)
            torch.manual_seed(cfg.seed + self.dist.rank)
            self.cfg, self.device, self.out = cfg, dev, Path(out)
            self.task = task or WbcTaskCfg(stability=StabilityCfg(enabled=bool(getattr(cfg, "stability", False))),
                                           domain_rand=DomainRandCfg(enabled=bool(getattr(cfg, "domain_rand", True))))
            self.out.mkdir(parents=True, exist_ok=True)
            if env is not None:
                self.env = env
            else:
                env_cfg = wbc_env_cfg(cfg.ppo.num_envs, self.task)
                env_cfg.seed = cfg.seed + self.dist.rank
                self.env = RslRlVecEnvWrapper(ManagerBasedRlEnv(cfg=env_cfg, device=dev))
            obs = self.env.get_observations()
            self.actor = WbcActor(WbcActorCfg(history_length=self.task.history_length)).to(dev)
            assert obs["actor"].shape[1] == self.actor.cfg.obs_dim, obs["actor"].shape
            self.critic = Critic(obs["critic"].shape[1]).to(dev)
            self.opt = torch.optim.Adam(list(self.actor.parameters()) + list(self.critic.parameters()),
                                        lr=cfg.ppo.learning_rate)
            self.lr = cfg.ppo.learning_rate
            self.distill = DistillationLoss(_teacher_distillation_cfg())
            self.teachers = {}
            self.proprio = None
            self.iteration = 0
            if resume:
                self._resume()
            distributed.broadcast_parameters(self.actor, self.critic)
            self.writer = SummaryWriter(str(self.out / "tb")) if self.dist.main else None
            if self.dist.main:
                (self.out / "train_cfg.json").write_text(json.dumps(
                    {**asdict(cfg), "wbc_task": json.loads(json.dumps(asdict(self.task), default=str))}, indent=1))

        def _context(self):
            n = self.env.num_envs
            return (torch.zeros(n, 10, device=self.device), torch.zeros(n, dtype=torch.bool, device=self.device))

        def save(self) -> Path:
            path = self.out / f"model_{self.iteration}.pt"
            if not self.dist.main:
                return path
            torch.save({"kind": "teacher-wbc", "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
                        "optimizer": self.opt.state_dict(), "iter": self.iteration, "lr": self.lr,
                        "actor_cfg": asdict(self.actor.cfg), "train_cfg": asdict(self.cfg),
                        "motion": motion_data_cfg(self.task),
                        "default_joint_pos": self.env.unwrapped.scene["robot"].data.default_joint_pos[0].cpu(),
                        "joint_names": list(self.env.unwrapped.scene["robot"].joint_names)}, path)
            return path

    return WbcTrainer()


# ----------------------------------------------------------------------------- as a distillation teacher

def is_wbc_checkpoint(path) -> bool:
    try:
        return torch.load(path, map_location="cpu", weights_only=False).get("kind") == "teacher-wbc"
    except Exception:   # noqa: BLE001 - not ours
        return False


def motion_data_cfg(task: WbcTaskCfg) -> dict:
    """The clip set a WBC teacher was trained on (stored in its checkpoint, so a student env can
    play the same clips for it)."""
    return {"clips": [str(c) for c in task.clips], "synth_kinds": list(task.synth_kinds), "cop_filter": task.cop_filter}


def checkpoint_motion_task(path) -> WbcTaskCfg:
    """WbcTaskCfg with the clip set stored in a teacher-wbc checkpoint (defaults for older ones)."""
    m = torch.load(path, map_location="cpu", weights_only=False).get("motion") or {}
    d = WbcTaskCfg()
    return WbcTaskCfg(clips=tuple(m.get("clips", d.clips)), synth_kinds=tuple(m.get("synth_kinds", d.synth_kinds)),
                      cop_filter=bool(m.get("cop_filter", d.cop_filter)))


def env_reference_fn(env, term_name: str = "motion"):
    """WbcTeacher.reference_fn for a teacher queried inside another env that plays clips in a
    MotionReference command term: the 35 reference terms of that term's current clip frame."""
    term = env.command_manager.get_term(term_name)
    return lambda command: reference_terms(term)


class WbcTeacher:
    """A trained WBC checkpoint as a distillation teacher: same call as OnnxTeacher,
    (proprio dict, 10-D command) -> (mean [N, 29], std [29]) in student action units (the WBC task
    uses the student's joint order, action scale and default offset, so units coincide).

    Its 35 reference terms come from `reference_fn(command)`. In distillation the student env plays
    motion clips (its `motion` term) and the trainer passes `env_reference_fn(env)`, so the teacher
    tracks a real clip frame. Without one, `reference_from_command` derives a stand-in from the
    student command (ref vxy = c[0:2], ref z = c[3], upright, yaw rate = c[2], ref joints = default
    pose)."""

    def __init__(self, checkpoint, num_envs: int, device: str = "cpu", std: float | None = None,
                 reference_fn=None) -> None:
        data = torch.load(checkpoint, map_location=device, weights_only=False)
        if data.get("kind") != "teacher-wbc":
            raise ValueError(f"{checkpoint}: not a teacher-wbc checkpoint")
        acfg = WbcActorCfg(**{k: tuple(v) if isinstance(v, list) else v for k, v in data["actor_cfg"].items()})
        self.actor = WbcActor(acfg).to(device).eval()
        self.actor.load_state_dict(data["actor"])
        self.default_joint_pos = data["default_joint_pos"].to(device)
        self.std = std
        self.device = device
        self.reference_fn = reference_fn or self.reference_from_command
        self.history = torch.zeros(num_envs, acfg.history_length, acfg.frame_dim, device=device)
        self.fresh = torch.ones(num_envs, dtype=torch.bool, device=device)

    def reference_from_command(self, command: torch.Tensor) -> torch.Tensor:
        n = command.shape[0]
        zeros = torch.zeros(n, 2, device=command.device)
        return torch.cat([command[:, 0:2], command[:, 3:4], zeros, command[:, 2:3],
                          self.default_joint_pos.expand(n, -1)], -1)

    def reset(self, done: torch.Tensor) -> None:
        self.fresh |= done.to(torch.bool)

    @torch.no_grad()
    def __call__(self, p: dict, command: torch.Tensor):
        g = p["projected_gravity"]
        roll_pitch = torch.stack([torch.atan2(-g[:, 1], -g[:, 2]), torch.asin(g[:, 0].clamp(-1, 1))], -1)
        frame = torch.cat([p["joint_pos_rel"], 0.05 * p["joint_vel"], roll_pitch, 0.25 * p["base_ang_vel"],
                           p["last_action"], self.reference_fn(command)], -1)
        self.history = torch.roll(self.history, -1, dims=1)
        self.history[:, -1] = frame
        # mjlab back-fills a fresh history with the first frame; do the same
        self.history[self.fresh] = frame[self.fresh].unsqueeze(1)
        self.fresh[:] = False
        mu = self.actor(self.history.flatten(1))
        std = self.actor.std if self.std is None else torch.full_like(self.actor.std, self.std)
        return mu, std
