"""Noise schedule and DDIM stepping, kept apart from the network (as diffusers does).

Training uses `NUM_LEVELS` discrete noise levels with linear betas from 1e-4 to 2e-2 (DDPM's schedule,
also the official MCTD model's). Sampling is deterministic DDIM (eta = 0) over `steps` evenly spaced
levels; *jumpy* mode keeps every `jump`-th of those levels, the cheap denoising that fast replanning
uses. A schedule object is built with its step count; it holds arrays, never weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

NUM_LEVELS = 1000
BETA_START = 1e-4
BETA_END = 2e-2


def alpha_bars(num_levels: int = NUM_LEVELS) -> torch.Tensor:
    """Cumulative signal fraction ᾱ_t for t = 0..num_levels-1 (linear betas)."""
    betas = torch.linspace(BETA_START, BETA_END, num_levels, dtype=torch.float64)
    return torch.cumprod(1.0 - betas, dim=0).float()


def add_noise(x0: torch.Tensor, noise: torch.Tensor, levels: torch.Tensor, abar: torch.Tensor) -> torch.Tensor:
    """q(x_t | x_0) with a noise level per token: `levels` has x0's shape without the last axis."""
    a = abar[levels].unsqueeze(-1)
    return a.sqrt() * x0 + (1.0 - a).sqrt() * noise


@dataclass(frozen=True)
class DDIMSchedule:
    """The levels one sampling pass visits, high to low, and the DDIM update between them."""

    steps: int
    jump: int = 1
    num_levels: int = NUM_LEVELS

    def __post_init__(self) -> None:
        if not 1 <= self.steps <= self.num_levels:
            raise ValueError(f"steps must be in 1..{self.num_levels}, got {self.steps}")
        if self.jump < 1:
            raise ValueError(f"jump must be >= 1, got {self.jump}")

    @property
    def levels(self) -> list[int]:
        """Visited levels, e.g. steps=4 over 1000 levels: [999, 749, 499, 249]; jumpy keeps every jump-th."""
        full = np.linspace(self.num_levels - 1, 0, self.steps, endpoint=False).round().astype(int)
        full = sorted(set(full.tolist()), reverse=True)
        return full[:: self.jump]

    def step(self, x_t: torch.Tensor, x0: torch.Tensor, i: int, abar: torch.Tensor) -> torch.Tensor:
        """From level `levels[i]` to the next (or to the clean sample after the last), eta = 0."""
        levels = self.levels
        a_t = abar[levels[i]]
        eps = (x_t - a_t.sqrt() * x0) / (1.0 - a_t).clamp_min(1e-8).sqrt()
        if i + 1 >= len(levels):
            return x0
        a_next = abar[levels[i + 1]]
        return a_next.sqrt() * x0 + (1.0 - a_next).sqrt() * eps
