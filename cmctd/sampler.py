"""The denoiser as the search sees it: a protocol, and the in-process implementation.

A tree never holds a model. It sends a `SampleRequest` plus a seed to a `Sampler`, which returns plans.
`ModelSampler` runs the model in this process; the Ray model-server actor implements the same call and
merges the requests of many trees into shared batches. The seed fixes the request's noise, so a plan
does not depend on which other requests shared its batch.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from cmctd.model import PlannerModel
from cmctd.sampling import SampleRequest, denoise, draw_noise


class Sampler(Protocol):
    """What the search calls: plans [B, H + 1, 2] for a request, deterministic in `seed`."""

    horizon: int
    frame_stack: int

    def sample(self, request: SampleRequest, seed: int, steps: int, jump: int = 1) -> np.ndarray: ...


class ModelSampler:
    """In-process sampler over one `PlannerModel`; counts its calls and samples."""

    def __init__(self, model: PlannerModel):
        self.model = model
        self.horizon = model.horizon
        self.frame_stack = model.config.frame_stack
        self.calls = 0
        self.samples = 0

    def sample(self, request: SampleRequest, seed: int, steps: int, jump: int = 1) -> np.ndarray:
        self.calls += 1
        self.samples += len(request)
        noise = draw_noise(self.model, len(request), np.random.default_rng(seed))
        return denoise(self.model, request, noise, steps, jump)
