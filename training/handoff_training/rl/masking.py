"""PPO on limp steps: samples whose action the env ignored carry no policy-gradient signal.

While a recovery-flagged env's fall delay runs (tasks/delayed_fall.py) the robot is limp: the
sampled action never reaches the actuators and every reward is masked to 0, so the log-probability
of that action has no influence on anything; its advantage is pure value-function error. Those
samples are dropped from the advantage normalisation, the clipped surrogate and the entropy bonus.
They stay in the value loss: the limp states are real states of the episode (the critic sees the
remaining delay, so their returns are learnable), and the value baseline at the first active
state is bootstrapped through them.
"""
from __future__ import annotations

import torch


def normalize_advantages(adv: torch.Tensor, active: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """(adv - mean) / (std + eps) over the active samples (std unbiased, as torch.std), 0 on the
    others; with every sample active this is the usual whole-batch normalisation."""
    active = active.to(torch.bool).reshape(adv.shape)
    w = active.to(adv.dtype)
    n = w.sum()
    mean = (adv * w).sum() / n.clamp_min(1.0)
    var = ((adv - mean).square() * w).sum() / (n - 1.0).clamp_min(1.0)
    return torch.where(active, (adv - mean) / (var.sqrt() + eps), torch.zeros_like(adv))


def _masked_mean(x: torch.Tensor, active: torch.Tensor) -> torch.Tensor:
    w = active.to(x.dtype)
    return (torch.where(active, x, torch.zeros_like(x))).sum() / w.sum().clamp_min(1.0)


def clipped_surrogate(logp: torch.Tensor, old_logp: torch.Tensor, adv: torch.Tensor, active: torch.Tensor,
                      clip: float) -> torch.Tensor:
    """PPO's clipped surrogate loss, mean over the active samples (0 when there are none).
    The inactive log-ratios are zeroed before exp, so whatever those samples hold cannot reach
    the loss or its gradient (not even as 0 * inf)."""
    active = active.to(torch.bool).reshape(logp.shape)
    log_ratio = torch.where(active, logp - old_logp, torch.zeros_like(logp))
    ratio = torch.exp(log_ratio)
    adv = torch.where(active, adv, torch.zeros_like(adv))
    per = torch.max(-adv * ratio, -adv * ratio.clamp(1.0 - clip, 1.0 + clip))
    return _masked_mean(per, active)


def masked_entropy(entropy: torch.Tensor, active: torch.Tensor) -> torch.Tensor:
    """Mean per-sample entropy over the active samples."""
    return _masked_mean(entropy, active.to(torch.bool).reshape(entropy.shape))
