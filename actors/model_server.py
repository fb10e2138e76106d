"""The model-server actor: one denoiser shared by every tree, batching their calls.

An async actor around a `Sampler` (a `cmctd.diffusion.model_server.ModelServer` in production) and the
`cmctd.runtime.batching.RequestBatcher` queue: each call is one whole sampling request (`sample_many`
carries a tree's calls that are in flight together in one round trip), and calls that arrive together
share one forward pass. Built from a picklable factory, so a restarted server rebuilds
the same model and the trees' retried calls complete.
"""

from __future__ import annotations

import asyncio
import os
from typing import Callable

import ray

from cmctd.runtime.batching import RequestBatcher
from cmctd.diffusion.sampler import MAX_BATCH


@ray.remote
class ModelServerActor:
    def __init__(self, factory: Callable, threads: int = 1, max_rows: int = MAX_BATCH):
        try:  # Ray sets OMP threads from num_cpus; measured fastest here with one torch thread
            import torch

            torch.set_num_threads(threads)
        except ImportError:
            pass
        self.sampler = factory()
        self.batcher = RequestBatcher(self.sampler, max_rows)

    async def sample(self, call):
        return await self.batcher.sample(call)

    async def sample_many(self, calls: list) -> list:
        """Several calls of one caller in one round trip; each is queued (and batched) on its own."""
        return list(await asyncio.gather(*(self.batcher.sample(c) for c in calls)))

    async def cancel(self, run: int) -> int:
        """Drop the queued calls of a stopped run; returns the rows dropped."""
        return self.batcher.cancel(run)

    async def info(self) -> dict:
        return {"horizon": self.sampler.horizon, "frame_stack": self.sampler.frame_stack, "pid": os.getpid(),
                "node": ray.get_runtime_context().get_node_id()}

    async def stats(self) -> dict:
        return self.batcher.stats()

    async def reset_stats(self) -> None:
        self.batcher.reset_stats()
