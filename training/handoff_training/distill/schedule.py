"""Cosine annealing of the distillation coefficients over the first N updates."""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class CosineScheduleCfg:
    start: float
    end: float
    num_updates: int = 60_000

    def __call__(self, update: int) -> float:
        """start at update 0, end at update >= num_updates, half-cosine in between."""
        if self.num_updates <= 0:
            return self.end
        t = min(max(update, 0), self.num_updates) / self.num_updates
        return self.end + (self.start - self.end) * 0.5 * (1.0 + math.cos(math.pi * t))
