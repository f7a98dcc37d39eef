"""The HANDOFF student task on mjlab (paper appendices A.4 and B.4).

Built on mjlab's G1 flat velocity config (same scene, sim settings, sensors, reset and push
events), with the velocity task's command, observations, actions, rewards, curriculum and
domain randomisation replaced by the student's:
  * command `handoff`: the 10-D c = [vx, vy, wz, z, pL(3), pR(3)] sampled per the
    student contract's ranges, plus the gait clock and the per-env recovery flag (context);
  * actor observation: one 107-D frame term (contract terms and scales, contract joint
    order) with an 11-frame history, which mjlab flattens oldest-first = frame_major;
  * critic observation: the current frame (true joint positions) | base lin vel 3 | root height 1 |
    wrist positions 6 | domain-randomisation parameters 99 (`StudentTaskCfg.domain_rand`,
    tasks/randomization.py: A.4's 95-D + actuation lag 1 + payload masses 3) | recovery flag 1
    and fall delay 1 (runs with recovery-flagged envs only);
  * domain randomisation (C.5, as the WBC teacher's): base mass, foot friction, PD gains, motor
    strength, encoder bias (in the actor's joint positions; the action term subtracts it from
    the targets), hand forces, per-env actuation delay (mjlab actuator delay buffers), payloads;
  * action: joint position targets in contract joint order, scale 0.25 effort/kp;
  * rewards: the B.4 task terms and the inherited TWIST2 regularisation: every B.1 regularisation
    term of the WBC teacher except joint_limit and self_collisions (`STUDENT_REWARD_WEIGHTS`);
  * recovery-flagged envs (20 %, drawn at reset) start in delayed fallen states
    (tasks/delayed_fall.py, the recovery teacher's reset): limp for d ~ U{1..250} steps after a
    root kick, rewards masked to 0 meanwhile, and no fall termination for them;
  * command `motion` (when `StudentTaskCfg.motion_reference`): clips played per env without
    touching the robot, so the WBC teacher queried during distillation gets real reference
    terms (joint angles and root terms of the current clip frame).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import torch

from mjlab.envs import ManagerBasedRlEnvCfg
from mjlab.envs import mdp as envs_mdp
from mjlab.managers.command_manager import CommandTerm, CommandTermCfg
from mjlab.managers.observation_manager import ObservationGroupCfg, ObservationTermCfg
from mjlab.managers.reward_manager import RewardTermCfg
from mjlab.managers.termination_manager import TerminationTermCfg
from mjlab.tasks.velocity import mdp as vel_mdp
from mjlab.utils.lab_api.math import quat_apply_inverse

from handoff_tools.config_fields import load_yaml
from handoff_training.export import TEMPLATE
from handoff_training.tasks.delayed_fall import (DelayedFall, DelayedFallActionCfg, FallenResetCfg,
                                                 delay_fraction, mask_rewards_during_delay)
from handoff_training.tasks import wbc_env as W
from handoff_training.tasks.randomization import DomainRandCfg, apply_domain_randomization, dr_params

_CONTRACT = load_yaml(TEMPLATE)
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
    fallen_reset: FallenResetCfg = field(default_factory=FallenResetCfg)   # flagged envs start fallen
    # z and wrist commands read from the reference clip frame (term `reference_term`) on this
    # fraction of envs, so they agree with what the WBC teacher tracks; 0 = sampled as above.
    rel_reference_upper_envs: float = 0.0
    reference_term: str = "motion"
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
        self.upper_from_ref = torch.zeros(n, dtype=torch.bool, device=dev)
        self.fall = DelayedFall.of(env) if cfg.fallen_reset.enabled else None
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

    def stance(self, ratio: float) -> torch.Tensor:
        return expected_stance(self.phase, self.standing, ratio)

    def reset(self, env_ids):
        if env_ids is None:
            env_ids = torch.arange(self.num_envs, device=self.device)
        self.recover[env_ids] = torch.rand(len(env_ids), device=self.device) < self.cfg.rel_recover_envs
        if self.fall is not None:
            # Runs after the reset events (mjlab resets commands after applying them), so the
            # kick lands on the freshly reset root state.
            f = self.cfg.fallen_reset
            delayed = self.recover[env_ids] & (torch.rand(len(env_ids), device=self.device) < f.ratio)
            self.fall.start(env_ids, delayed, f)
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
        self.upper_from_ref[env_ids] = torch.rand(k, device=self.device) < self.cfg.rel_reference_upper_envs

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
        self._follow_reference(env_ids)

    def _follow_reference(self, env_ids) -> None:
        if self.cfg.rel_reference_upper_envs <= 0.0:
            return
        mask = self.upper_from_ref.clone()
        if env_ids is not None:
            only = torch.zeros_like(mask)
            only[env_ids] = True
            mask &= only
        if mask.any():
            if self.cfg.reference_term not in self._env.command_manager.active_terms:
                raise ValueError(f"rel_reference_upper_envs needs the '{self.cfg.reference_term}' clip term "
                                 "(StudentTaskCfg.motion_reference)")
            ref = self._env.command_manager.get_term(self.cfg.reference_term)
            upper = reference_upper_command(ref, wrist_body_ids(self._env))
            upper = torch.maximum(torch.minimum(upper, self.hi[3:]), self.lo[3:])
            self.command_buf[mask, 3:] = upper[mask]

    def _update_metrics(self) -> None:
        v = self.robot.data.root_link_lin_vel_b
        w = self.robot.data.root_link_ang_vel_b
        self.metrics["error_vel_xy"] = torch.linalg.vector_norm(self.command_buf[:, :2] - v[:, :2], dim=-1)
        self.metrics["error_wz"] = (self.command_buf[:, 2] - w[:, 2]).abs()


def expected_stance(phase: torch.Tensor, standing: torch.Tensor, ratio: float) -> torch.Tensor:
    """Expected contact per foot [N, 2]: stance in the first `ratio` of each foot's cycle (phase
    in [-pi, pi)); both feet while the clock is frozen by a stand-still command."""
    frac = (phase + math.pi) / (2 * math.pi)
    return (frac < ratio) | standing.unsqueeze(-1)


def reference_upper_command(ref, wrist_ids: torch.Tensor) -> torch.Tensor:
    """[N, 7] = the clip frame's root height (terrain origin) and both wrist positions in its
    pelvis frame: the 10-D command's z, pL, pR that a clip frame stands for."""
    rel = ref.body_pos_w[:, wrist_ids] - ref.root_pos_w.unsqueeze(1)
    quat = ref.root_quat_w.unsqueeze(1).expand(-1, rel.shape[1], -1)
    wrists = quat_apply_inverse(quat, rel).reshape(rel.shape[0], -1)
    z = (ref.root_pos_w[:, 2] - ref.offset[:, 2]).unsqueeze(-1)
    return torch.cat([z, wrists], -1)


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


def recovery_flag(env) -> torch.Tensor:
    """Privileged [N, 1]: the per-env recovery flag (A.4's context). Flagged envs have no fall
    termination, so their value differs also after the fall delay has run out."""
    return _handoff(env).recover.float().unsqueeze(-1)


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


def _handoff(env) -> HandoffCommand:
    return env.command_manager.get_term("handoff")


def gait_phase_contact(env, stance_ratio: float = 0.6) -> torch.Tensor:
    """Fraction of feet whose ground contact matches the student gait clock's expected stance
    (the locomotion teacher's kernel; the clock is conditioned on the commanded motion)."""
    contact = env.scene["feet_ground_contact"].data.found > 0
    return (_handoff(env).stance(stance_ratio) == contact).float().mean(-1)


def feet_air_time_gait(env, target: float = 0.5) -> torch.Tensor:
    """B.1's swing-time bonus (target 0.5 s), gait-gated: paid only while the gait clock runs
    (no bonus for stepping under a stand-still command)."""
    return W.air_time_bonus(env, target) * (~_handoff(env).standing).float()


def bad_orientation_unless_recovering(env, limit_angle: float) -> torch.Tensor:
    """Fall termination for the envs that are not recovery-flagged: flagged envs start fallen
    and are meant to get up."""
    return vel_mdp.bad_orientation(env, limit_angle=limit_angle) & ~_handoff(env).recover


# B.4, task block.
B4_TASK_WEIGHTS: dict[str, float] = {
    "tracking_hand_pos": 6.0, "tracking_root_translation_z": 1.0, "tracking_root_rotation": 1.0,
    "tracking_root_linear_vel": 1.0, "tracking_root_angular_vel": 1.0, "gait_phase_contact": 0.5,
}
# B.4 inherits all of B.1's regularisation except these two.
B4_DROPPED_FROM_B1: tuple[str, ...] = ("joint_limit", "self_collisions")
STUDENT_REWARD_WEIGHTS: dict[str, float] = {
    **B4_TASK_WEIGHTS,
    **{k: w for k, w in W.WBC_REWARD_WEIGHTS.items() if not k.startswith("tracking_") and k not in B4_DROPPED_FROM_B1},
}


@dataclass(frozen=True)
class StudentTaskCfg:
    command: HandoffCommandCfg = field(default_factory=HandoffCommandCfg)
    reward_weights: dict = field(default_factory=lambda: dict(STUDENT_REWARD_WEIGHTS))
    gait_phase_contact: bool = True        # B.4 lists it "(when on)": the switch
    hand_pos_std: float = 0.1
    stance_ratio: float = 0.6              # gait_phase_contact, as the locomotion teacher's
    air_time_target_s: float = 0.5
    fall_limit_angle_deg: float = 70.0
    motion_reference: bool = True          # play clips (term `motion`) for the WBC teacher
    motion: W.WbcTaskCfg = field(default_factory=W.WbcTaskCfg)   # which clips (clips / synth_kinds / cop_filter)
    # C.5 domain randomisation + payload masses, critic-only (`dr_params`); enabled=False keeps
    # the critic block (nominal values) so DR on/off runs share the critic shape.
    domain_rand: DomainRandCfg = DomainRandCfg()


def student_reward_terms(task: StudentTaskCfg) -> dict[str, RewardTermCfg]:
    funcs = {
        "tracking_hand_pos": (track_hand_pos, {"std": task.hand_pos_std}),
        "tracking_root_translation_z": (track_root_z, {}),
        "tracking_root_rotation": (track_root_rotation, {}),
        "tracking_root_linear_vel": (track_lin_vel, {}),
        "tracking_root_angular_vel": (track_ang_vel, {}),
        "gait_phase_contact": (gait_phase_contact, {"stance_ratio": task.stance_ratio}),
        "alive": (envs_mdp.is_alive, {}), "feet_slip": (W.feet_slip, {}),
        "feet_contact_forces": (W.feet_contact_forces, {}), "feet_stumble": (W.feet_stumble, {}),
        "dof_pos_limits": (W.dof_pos_limits_gauss, {}), "dof_torque_limits": (W.dof_torque_limits, {}),
        "dof_vel": (envs_mdp.joint_vel_l2, {}), "dof_acc": (envs_mdp.joint_acc_l2, {}),
        "action_rate_l2": (envs_mdp.action_rate_l2, {}),
        "feet_air_time": (feet_air_time_gait, {"target": task.air_time_target_s}),
        "ang_vel_xy": (ang_vel_xy_l2, {}), "ankle_dof_acc": (W.ankle_dof_acc, {}),
        "ankle_dof_vel": (W.ankle_dof_vel, {}),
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


# ----------------------------------------------------------------------------- config

def student_env_cfg(num_envs: int = 4096, task: StudentTaskCfg | None = None) -> ManagerBasedRlEnvCfg:
    from mjlab.asset_zoo.robots import G1_ACTION_SCALE
    from mjlab.tasks.velocity.config.g1.env_cfgs import unitree_g1_flat_env_cfg

    task = task or StudentTaskCfg()
    cfg = unitree_g1_flat_env_cfg()
    cfg.scene.num_envs = num_envs
    cfg.commands = {}
    if task.motion_reference:   # first, so the handoff term reads this step's clip frame
        cfg.commands["motion"] = W.MotionReferenceCfg(task=task.motion, reference_state_init=False,
                                                      resample_at_end=True)
    cfg.commands["handoff"] = replace(task.command)
    # Limp while a recovery-flagged env's fall delay runs (a plain position action otherwise).
    cfg.actions = {"joint_pos": DelayedFallActionCfg(entity_name="robot", actuator_names=JOINT_NAMES,
                                                     preserve_order=True, scale=G1_ACTION_SCALE,
                                                     use_default_offset=True)}
    # Critic: true joint positions (the bias is in dr_params), A.4's privileged terms, then DR.
    critic_terms = {"frame": ObservationTermCfg(func=student_frame, params={"biased": False}),
                    "extras": ObservationTermCfg(func=critic_extras),
                    "dr_params": ObservationTermCfg(func=dr_params, params={"cfg": task.domain_rand})}
    # Privileged recovery flag and remaining fall delay (the masked rewards depend on it), only
    # where envs can be flagged: the critic of a run without recovery keeps its shape.
    if task.command.rel_recover_envs > 0:
        critic_terms["recover"] = ObservationTermCfg(func=recovery_flag)
    if task.command.fallen_reset.enabled and task.command.rel_recover_envs > 0:
        critic_terms["fall_delay"] = ObservationTermCfg(func=delay_fraction)
    cfg.observations = {
        "actor": ObservationGroupCfg(
            terms={"frame": ObservationTermCfg(func=student_frame, history_length=11, flatten_history_dim=True)},
            concatenate_terms=True, enable_corruption=False),
        "critic": ObservationGroupCfg(terms=critic_terms, concatenate_terms=True, enable_corruption=False),
    }
    cfg.rewards = student_reward_terms(task)
    cfg.terminations = {
        "time_out": TerminationTermCfg(func=vel_mdp.time_out, time_out=True),
        "fell_over": TerminationTermCfg(func=bad_orientation_unless_recovering,
                                        params={"limit_angle": math.radians(task.fall_limit_angle_deg)}),
    }
    cfg.curriculum = {}
    cfg.metrics = {}
    # Replaces the velocity task's friction / encoder-bias / CoM events by ours (off: none), adds
    # the payloads and, with a lag, mjlab's actuator delay buffers (targets reach the PD late).
    apply_domain_randomization(cfg, task.domain_rand)
    return finalize_rewards(cfg)
