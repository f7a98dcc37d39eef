"""Fixed-capacity FIFO ring buffer of (s, s') transition pairs (paper C.5: 100,000 entries)."""
from __future__ import annotations

import torch


class TransitionReplay:
    """Ring buffer: inserting past capacity overwrites the oldest entries first (FIFO)."""

    def __init__(self, capacity: int, feature_dim: int, device="cpu") -> None:
        self.capacity, self.feature_dim, self.device = int(capacity), int(feature_dim), device
        self.s = torch.zeros(self.capacity, feature_dim, device=device)
        self.s_next = torch.zeros(self.capacity, feature_dim, device=device)
        self.ptr = 0        # next write slot
        self.size = 0

    def __len__(self) -> int:
        return self.size

    @torch.no_grad()
    def insert(self, s: torch.Tensor, s_next: torch.Tensor) -> None:
        n = s.shape[0]
        if n == 0:
            return
        if n > self.capacity:       # only the newest `capacity` survive
            s, s_next, n = s[-self.capacity:], s_next[-self.capacity:], self.capacity
        idx = (self.ptr + torch.arange(n, device=self.device)) % self.capacity
        self.s[idx] = s.to(self.device, torch.float32)
        self.s_next[idx] = s_next.to(self.device, torch.float32)
        self.ptr = (self.ptr + n) % self.capacity
        self.size = min(self.capacity, self.size + n)

    def sample(self, batch: int, generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        if self.size == 0:
            raise RuntimeError("sample from an empty replay")
        idx = torch.randint(0, self.size, (batch,), device=self.device, generator=generator)
        return self.s[idx], self.s_next[idx]

    def ordered(self) -> tuple[torch.Tensor, torch.Tensor]:
        """All entries oldest first (for tests and inspection)."""
        if self.size < self.capacity:
            idx = torch.arange(self.size, device=self.device)
        else:
            idx = (self.ptr + torch.arange(self.capacity, device=self.device)) % self.capacity
        return self.s[idx], self.s_next[idx]
