"""The request batcher: concurrent sampling calls merged into batches, one schedule per pass, in the
search's reading order, and a stopped run's queued calls dropped."""

import asyncio

import numpy as np

from tests.line_sampler import LineSampler

from cmctd.diffusion.request import candidates_request
from cmctd.diffusion.sampler import SampleCall
from cmctd.runtime.batching import RequestBatcher


class CountingSampler(LineSampler):
    def __init__(self, delay: float = 0.0):
        super().__init__(delay)
        self.batch_sizes = []
        self.batch_schedules = []
        self.batch_keys = []

    def sample_many(self, calls):
        self.batch_sizes.append(len(calls))
        self.batch_schedules.append({(c.steps, c.jump) for c in calls})
        self.batch_keys.append([c.priority for c in calls])
        return super().sample_many(calls)


def test_batcher_merges_concurrent_calls_and_keeps_each_result():
    request = candidates_request([[0.0, 0.0]], (8.0, 0.0), (0.0, 1.0), 4)
    calls = [SampleCall(request, seed, 10) for seed in range(6)]
    sampler = CountingSampler()
    batcher = RequestBatcher(sampler)

    async def main():
        return await asyncio.gather(*(batcher.sample(c) for c in calls))

    merged = asyncio.run(main())
    assert sampler.batch_sizes[0] > 1 and sum(sampler.batch_sizes) == 6 and len(sampler.batch_sizes) < 6
    direct = LineSampler().sample_many(calls)
    assert all(np.array_equal(m, d) for m, d in zip(merged, direct))
    assert batcher.stats()["calls"] == 6


def test_batcher_passes_hold_one_schedule_oldest_first_within_the_row_cap():
    request = candidates_request([[0.0, 0.0]], (8.0, 0.0), (0.0, 1.0), 4)
    calls = [SampleCall(request, seed, 10, jump=1 + seed % 2) for seed in range(8)]   # two schedules
    sampler = CountingSampler()
    batcher = RequestBatcher(sampler, max_rows=12)               # three 4-row calls per pass at most

    async def main():
        return await asyncio.gather(*(batcher.sample(c) for c in calls))

    merged = asyncio.run(main())
    assert sampler.batch_schedules == [{(10, 1)}, {(10, 2)}, {(10, 1)}, {(10, 2)}]
    assert sampler.batch_sizes == [3, 3, 1, 1]
    assert batcher.stats()["forward_passes"] == 4 and batcher.stats()["samples"] == 32
    direct = LineSampler().sample_many(calls)
    assert all(np.array_equal(m, d) for m, d in zip(merged, direct))


def test_batcher_serves_the_search_reading_order_first_whatever_the_arrival_order():
    request = candidates_request([[0.0, 0.0]], (8.0, 0.0), (0.0, 1.0), 4)
    keys = [(r, t, c) for r in range(2) for t in range(3) for c in range(2)]          # round, tree, call
    results = []
    for order_seed in range(3):
        arrival = list(np.random.default_rng(order_seed).permutation(len(keys)))
        calls = [SampleCall(request, 100 + k, 10, priority=keys[k]) for k in arrival]
        sampler = CountingSampler()
        batcher = RequestBatcher(sampler, max_rows=8)                  # two 4-row calls per pass

        async def main():
            return await asyncio.gather(*(batcher.sample(c) for c in calls))

        got = asyncio.run(main())
        assert sampler.batch_keys == [sorted(keys)[i:i + 2] for i in range(0, len(keys), 2)]
        results.append({c.priority: g for c, g in zip(calls, got)})
    for k in keys:                                                      # each call's plans: its seed's
        assert np.array_equal(results[0][k], results[1][k]) and np.array_equal(results[0][k], results[2][k])


def test_batcher_cancel_drops_the_queued_calls_of_a_stopped_run():
    request = candidates_request([[0.0, 0.0]], (8.0, 0.0), (0.0, 1.0), 4)
    sampler = CountingSampler(delay=0.05)
    batcher = RequestBatcher(sampler, max_rows=4)

    async def main():
        first = asyncio.ensure_future(batcher.sample(SampleCall(request, 1, 10, run=5)))
        await asyncio.sleep(0.01)                                       # the first pass is running
        queued = [asyncio.ensure_future(batcher.sample(SampleCall(request, s, 10, run=r)))
                  for s, r in ((2, 5), (3, 5), (4, 6), (5, 0))]
        await asyncio.sleep(0)
        assert batcher.cancel(5) == 8                                   # two 4-row calls of run 5
        return await first, await asyncio.gather(*queued)

    first, (a, b, c, d) = asyncio.run(main())
    assert first is not None and a is None and b is None and c is not None and d is not None
    assert batcher.stats()["cancelled_calls"] == 2 and batcher.stats()["samples"] == 12
