"""The model-server actor's queue: concurrent sampling calls of all trees, merged into forward passes.

Calls that arrive while a forward pass runs wait in the queue; when it is done, the next pass takes
the waiting call the search will read first (smallest `SampleCall.priority`: round, tree, call; ties
by arrival) and every other waiting call with its DDIM schedule in that order, up to `max_rows` rows
(`cmctd.diffusion.sampler.schedule_batches`, the same rule as the in-process server), so one batch here is
exactly one forward pass of a `ModelServer` with the same cap, and the report the search waits for is
never starved by work it reads later. `cancel(run)`
drops the queued calls of a stopped run (their callers get None). Plans do not depend on the order:
each call's noise comes from its own seed. An idle server starts at once:
measured here, waiting a few ms to gather the calls a tree sends together drained the pipeline (the
tree had nothing left in flight) and cost more than the larger batch gained. The denoising runs in one
worker thread, so the event loop keeps accepting calls meanwhile.

Statistics: `calls`, `samples` (rows denoised: one row is one candidate plan, the unit the search's
`samples` counts too), `forward_passes`, rows per pass, queue wait per call, busy seconds, and the
calls and rows dropped by `cancel` (never denoised).
"""

from __future__ import annotations

import asyncio
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from cmctd.diffusion.sampler import MAX_BATCH, SampleCall, Sampler, ServerStats, schedule_batches


class RequestBatcher:
    def __init__(self, sampler: Sampler, max_rows: int = MAX_BATCH):
        self.sampler = sampler
        self.max_rows = max_rows
        self._pending: list[tuple[SampleCall, asyncio.Future, float]] = []
        self._executor = ThreadPoolExecutor(1, thread_name_prefix="denoise")
        self._busy = False
        self.reset_stats()

    def reset_stats(self) -> None:
        self.served = ServerStats()
        self.wait_seconds = 0.0
        self.batch_rows: list[int] = []
        self.cancelled_calls = 0
        self.cancelled_rows = 0

    async def sample(self, call: SampleCall) -> np.ndarray:
        future = asyncio.get_running_loop().create_future()
        self._pending.append((call, future, time.perf_counter()))
        self._wake()
        return await future

    def _wake(self) -> None:
        if not self._busy and self._pending:
            self._busy = True
            asyncio.ensure_future(self._drain())

    def _next_batch(self) -> list[tuple[SampleCall, asyncio.Future, float]]:
        """The forward pass of the first waiting call in the search's reading order, taken out of the queue."""
        ranked = sorted(self._pending, key=lambda item: item[0].priority)      # stable: ties by arrival
        if not ranked:
            return []
        chosen = schedule_batches([c for c, _, _ in ranked], self.max_rows)[0]
        taken = {id(ranked[i]) for i in chosen}
        batch = [ranked[i] for i in chosen]
        self._pending = [item for item in self._pending if id(item) not in taken]
        return batch

    def cancel(self, run: int) -> int:
        """Drop the queued calls of run `run` and earlier runs (not calls without a run); returns the rows."""
        dropped = [item for item in self._pending if 0 < item[0].run <= run]
        self._pending = [item for item in self._pending if not 0 < item[0].run <= run]
        for _, f, _ in dropped:
            if not f.done():
                f.set_result(None)
        rows = sum(len(c.request) for c, _, _ in dropped)
        self.cancelled_calls += len(dropped)
        self.cancelled_rows += rows
        return rows

    async def _drain(self) -> None:
        loop = asyncio.get_running_loop()
        try:
            while True:
                batch = self._next_batch()
                if not batch:
                    break
                t0 = time.perf_counter()
                self.wait_seconds += sum(t0 - t for _, _, t in batch)
                try:
                    plans = await loop.run_in_executor(self._executor, self.sampler.sample_many,
                                                       [c for c, _, _ in batch])
                except Exception as e:  # every waiting caller sees the error
                    for _, f, _ in batch:
                        if not f.done():
                            f.set_exception(e)
                    continue
                rows = sum(len(c.request) for c, _, _ in batch)
                self.served.record(len(batch), rows, time.perf_counter() - t0)
                self.batch_rows.append(rows)
                for (_, f, _), p in zip(batch, plans):
                    if not f.done():
                        f.set_result(p)
        finally:
            self._busy = False

    def stats(self) -> dict:
        calls = self.served.calls
        return {**self.served.to_dict(), "median_batch": float(np.median(self.batch_rows or [0])),
                "mean_wait_ms": round(1e3 * self.wait_seconds / calls, 2) if calls else 0.0,
                "cancelled_calls": self.cancelled_calls, "cancelled_samples": self.cancelled_rows}
