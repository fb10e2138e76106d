"""The in-process denoiser: runs the calls of one or many trees as shared batched forward passes.

Calls with the same DDIM schedule (steps, jump) are concatenated row-wise, each with the noise drawn
from its own seed (on the CPU, so a plan does not depend on the device), and denoised together in
chunks of at most `max_batch` rows, on the GPU when the process has one (a Ray replica placed with
`num_gpus=1`; that path has not been run on a GPU yet). The Ray model-server
actor wraps this class; in-process composers use it directly, which makes it the baseline of the
batching benchmark. It keeps the statistics the server reports: batches, rows, busy time.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from cmctd.diffusion.model import PlannerModel
from cmctd.diffusion.request import concat_requests
from cmctd.diffusion.sampler import MAX_BATCH, SampleCall, ServerStats, schedule_batches
from cmctd.diffusion.sampling import denoise, draw_noise
from cmctd.diffusion.model import load_model


class ModelServer:
    """A `Sampler` over one `PlannerModel` that merges the calls it is given into shared batches."""

    def __init__(self, model: PlannerModel, max_batch: int = MAX_BATCH, device: str | None = None):
        self.device = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        model.net.to(self.device)
        self.model = model
        self.horizon = model.horizon
        self.frame_stack = model.config.frame_stack
        self.max_batch = max_batch
        self.stats = ServerStats()

    def sample_many(self, calls: list[SampleCall]) -> list[np.ndarray]:
        """Plans for every call: one forward pass per batch of `schedule_batches`."""
        out: list[np.ndarray | None] = [None] * len(calls)
        for batch in schedule_batches(calls, self.max_batch):
            first = calls[batch[0]]
            plans = self._forward([calls[i] for i in batch], first.steps, first.jump)
            for i, p in zip(batch, plans):
                out[i] = p
        return out  # type: ignore[return-value]

    def _forward(self, calls: list[SampleCall], steps: int, jump: int) -> list[np.ndarray]:
        t0 = time.perf_counter()
        request = concat_requests([c.request for c in calls], self.frame_stack + 1)
        noise = torch.cat([draw_noise(self.model, len(c.request), np.random.default_rng(c.seed)) for c in calls])
        if self.device.type == "cpu":
            plans = denoise(self.model, request, noise, steps, jump)
        else:   # every tensor `denoise` makes lands beside the weights (a mode, so only off the CPU)
            with self.device:
                plans = denoise(self.model, request, noise.to(self.device), steps, jump)
        self.stats.record(len(calls), len(request), time.perf_counter() - t0)
        return np.split(plans, np.cumsum([len(c.request) for c in calls])[:-1])


def load_server(maze: str, checkpoint=None) -> ModelServer:
    """A server over `maze`'s model (the shipped checkpoint unless `checkpoint`): the factory that the
    model-server actor is built from, so a restarted actor rebuilds it."""
    return ModelServer(load_model(maze, checkpoint))
