"""The student task's command `handoff`: the 10-D c = [vx, vy, wz, z, pL(3), pR(3)] sampled per
the student contract's ranges, plus the gait clock (as the runtime's) and the per-env recovery
flag (context); flagged envs can start in delayed fallen states (tasks/delayed_fall.py)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from mjlab.managers.command_manager import CommandTerm, CommandTermCfg
from mjlab.utils.lab_api.math import quat_apply_inverse

from handoff_training.contract import (COMMAND_HOLD, GAIT_OFFSETS, GAIT_PERIOD_S, STAND_STILL_ANG, STAND_STILL_LIN,
                                       command_ranges)
from handoff_training.tasks.common.indices import wrist_body_ids
from handoff_training.tasks.delayed_fall import DelayedFall, FallenResetCfg


@dataclass(kw_only=True)
class HandoffCommandCfg(CommandTermCfg):
    entity_name: str = "robot"
    resampling_time_range: tuple[float, float] = (3.0, 8.0)
    ranges: tuple[tuple[float, float], ...] = field(default_factory=command_ranges)
    hold: tuple[float, ...] = COMMAND_HOLD
    rel_standing_envs: float = 0.2     # velocity part zero (alpha ~ 0: WBC teacher regime)
    rel_hold_upper_envs: float = 0.5   # z and wrists at the hold values (plain walking)
    rel_recover_envs: float = 0.2      # recovery flag at reset (paper C.2)
    fallen_reset: FallenResetCfg = field(default_factory=FallenResetCfg)   # flagged envs start fallen
    # z and wrist commands read from the reference clip frame (term `reference_term`) on this
    # fraction of envs, so they agree with what the WBC teacher tracks; 0 = sampled as above.
    rel_reference_upper_envs: float = 0.0
    reference_term: str = "motion"
    gait_period_s: float = GAIT_PERIOD_S
    gait_offsets: tuple[float, float] = GAIT_OFFSETS
    stand_still_lin: float = STAND_STILL_LIN
    stand_still_ang: float = STAND_STILL_ANG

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


def handoff_command(env, command_name: str = "handoff") -> HandoffCommand:
    """The env's 10-D command term (with the gait clock and recovery flags)."""
    return env.command_manager.get_term(command_name)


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


class AxisAlignedCommand(HandoffCommand):
    """Non-RandCmd: each sample keeps one of (vx, vy, wz) and zeroes the other two."""

    def _resample_command(self, env_ids):
        super()._resample_command(env_ids)
        keep = torch.randint(0, 3, (len(env_ids),), device=self.device)
        mask = torch.nn.functional.one_hot(keep, 3).to(self.command_buf.dtype)
        self.command_buf[env_ids, 0:3] *= mask


@dataclass(kw_only=True)
class AxisAlignedCommandCfg(HandoffCommandCfg):
    def build(self, env):
        return AxisAlignedCommand(self, env)
