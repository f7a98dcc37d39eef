"""The WBC teacher's actor (appendix A.1): an 11-frame history encoded by a temporal conv into a
64-D latent, joined by the current frame's 35 reference terms -> (512, 256, 128) ELU -> 29."""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from handoff_training.models.student import RunningNormalizer, TemporalConvEncoder, mlp
from handoff_training.tasks.wbc.config import FRAME_DIM, REF_DIM, REF_OFFSET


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
