"""Per-dimension diagonal-Gaussian KL and the active-subset mean (appendix C.2)."""
from __future__ import annotations

import torch


def diag_gaussian_kl(mu_s: torch.Tensor, std_s: torch.Tensor, mu_t: torch.Tensor, std_t: torch.Tensor) -> torch.Tensor:
    """KL(N(mu_s, std_s) || N(mu_t, std_t)) per dimension (no reduction, broadcasting).

    D^(i) = log(std_t/std_s) + (std_s^2 + (mu_s - mu_t)^2) / (2 std_t^2) - 1/2
    """
    return torch.log(std_t / std_s) + (std_s.square() + (mu_s - mu_t).square()) / (2.0 * std_t.square()) - 0.5


def masked_mean(values: torch.Tensor, sample_mask: torch.Tensor) -> torch.Tensor:
    """Mean of `values` [N, d] over the flagged samples and all d dims: sum(mask*v) / (sum(mask) * d).

    An empty subset gives 0 (and a zero gradient), not NaN.
    """
    mask = sample_mask.to(values.dtype).reshape(-1, 1)
    denom = mask.sum() * values.shape[-1]
    return (values * mask).sum() / denom.clamp_min(1.0)
