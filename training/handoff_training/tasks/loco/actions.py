"""The loco task's action: the policy drives the 15-D body slice; the 14 arm joints follow motion
samples blended in by a curriculum (arm target = default + b * m(t), b ramping 0 -> 1)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from mjlab.envs.mdp.actions import JointPositionAction, JointPositionActionCfg

from handoff_training.tasks.loco.config import BODY_DOF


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
