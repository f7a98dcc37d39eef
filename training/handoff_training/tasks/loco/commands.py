"""The loco task's command `twist`: mjlab's UniformVelocityCommand + the contract's gait clock
(period, offsets, stand-still freeze) giving the 4-D phase [sin phiL, cos phiL, sin phiR, cos phiR]."""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from mjlab.tasks.velocity.mdp import UniformVelocityCommandCfg
from mjlab.tasks.velocity.mdp.velocity_command import UniformVelocityCommand

from handoff_training.contract import GAIT_OFFSETS, GAIT_PERIOD_S, STAND_STILL_ANG, STAND_STILL_LIN


@dataclass(kw_only=True)
class LocoCommandCfg(UniformVelocityCommandCfg):
    gait_period_s: float = GAIT_PERIOD_S
    gait_offsets: tuple[float, float] = GAIT_OFFSETS
    stand_still_lin: float = STAND_STILL_LIN
    stand_still_ang: float = STAND_STILL_ANG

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
