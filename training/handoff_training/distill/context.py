"""Context channels: the regime signal x_t = (||c_vel||, recover_t) and what is derived from it.

A channel is a named per-sample scalar in [0, 1] computed from the batch context
(the 10-D command, the recovery flag, ...). KL terms weight and mask their samples by
channels, so a new teacher needs one new channel, not new loss code.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch

Context = dict[str, torch.Tensor]   # raw per-sample context: "command" [N,10], "recover" [N]


def velocity_norm(command: torch.Tensor) -> torch.Tensor:
    """||c_vel|| = sqrt(vx^2 + vy^2 + wz^2) of c = [vx, vy, wz, z, pL, pR]."""
    return torch.linalg.vector_norm(command[..., 0:3], dim=-1)


def sigmoid_gate(x: torch.Tensor, threshold: float, width: float) -> torch.Tensor:
    return torch.sigmoid((x - threshold) / width)


@dataclass(frozen=True)
class ContextChannelCfg:
    name: str
    fn: Callable[[Context], torch.Tensor]


def alpha_channel(threshold: float = 0.1, width: float = 0.02) -> ContextChannelCfg:
    """alpha = sigma((||c_vel|| - 0.1) / 0.02): 0 -> WBC teacher, 1 -> locomotion teacher."""
    return ContextChannelCfg("alpha", lambda ctx: sigmoid_gate(velocity_norm(ctx["command"]), threshold, width))


def recover_channel() -> ContextChannelCfg:
    """The binary recovery flag set at reset on a fraction of envs."""
    return ContextChannelCfg("recover", lambda ctx: ctx["recover"].to(torch.float32))
