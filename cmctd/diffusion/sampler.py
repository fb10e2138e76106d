"""The denoiser as the search sees it: a protocol, and one sampling call as a record.

A tree never holds a model. It sends `SampleCall`s (a request, the seed that fixes its noise, DDIM steps
and jump) to a `Sampler` and gets plans back. `sample_many` hands over several independent calls at
once, so a server can run them in one batch (`cmctd.diffusion.model_server.ModelServer`, in this process) or keep
them in flight together (the Ray model-server actor). The seed fixes each call's noise, so a plan does
not depend on which other calls shared its batch. This module never imports torch: Ray tree actors use it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from cmctd.diffusion.request import SampleRequest


@dataclass(frozen=True)
class SampleCall:
    """One unit of work for a denoiser: plans for `request` from noise seeded by `seed`. `priority`: the
    call's place in the order the search reads results (round, tree, call; smaller first) and `run`:
    the search run it belongs to (0: none), by which a stopped run's queued calls are dropped; neither
    changes the plans."""

    request: SampleRequest
    seed: int
    steps: int
    jump: int = 1
    priority: tuple[int, ...] = ()
    run: int = 0


class Sampler(Protocol):
    """What the search calls: plans [B, H + 1, 2] per call, deterministic in the call's seed (None for a
    call dropped because its run was stopped)."""

    horizon: int
    frame_stack: int

    def sample_many(self, calls: list[SampleCall]) -> list[np.ndarray]: ...


def sample_one(sampler: Sampler, request: SampleRequest, seed: int, steps: int, jump: int = 1) -> np.ndarray:
    """Plans for one request (a one-call `sample_many`)."""
    return sampler.sample_many([SampleCall(request, seed, steps, jump)])[0]


#: Rows per forward pass: measured fastest on the development CPU (docs/results.md, model-server batching).
MAX_BATCH = 512


def schedule_batches(calls: list[SampleCall], cap: int = MAX_BATCH) -> list[list[int]]:
    """How calls share forward passes: indices of calls with the same DDIM schedule (steps, jump), in
    order of first arrival, in consecutive groups of at most `cap` rows (a larger call is alone). The one
    batching rule: the in-process server and the model-server actor's queue both use it (torch-free: tree actors import
    this module when they deserialise the server's handle)."""
    by_schedule: dict[tuple[int, int], list[int]] = {}
    for i, call in enumerate(calls):
        by_schedule.setdefault((call.steps, call.jump), []).append(i)
    batches = []
    for members in by_schedule.values():
        current, rows = [], 0
        for i in members:
            n = len(calls[i].request)
            if current and rows + n > cap:
                batches.append(current)
                current, rows = [], 0
            current.append(i)
            rows += n
        batches.append(current)
    return batches


@dataclass
class ServerStats:
    """Counters of a model server (in-process, or the actor's queue): forward passes, calls and rows
    served, seconds spent denoising. A sample is one row: one candidate plan, as the search counts it."""

    batches: int = 0
    calls: int = 0
    samples: int = 0
    busy_seconds: float = 0.0
    max_batch: int = 0

    def record(self, calls: int, rows: int, seconds: float) -> None:
        """One forward pass of `calls` calls and `rows` rows that took `seconds`."""
        self.batches += 1
        self.calls += calls
        self.samples += rows
        self.max_batch = max(self.max_batch, rows)
        self.busy_seconds += seconds

    def to_dict(self) -> dict:
        return {"forward_passes": self.batches, "calls": self.calls, "samples": self.samples,
                "mean_batch": round(self.samples / self.batches, 1) if self.batches else 0.0,
                "max_batch": self.max_batch, "busy_s": round(self.busy_seconds, 3),
                "samples_per_busy_s": round(self.samples / self.busy_seconds, 1) if self.busy_seconds else 0.0}
