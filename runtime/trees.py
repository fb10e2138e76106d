"""Where a search's trees grow, and the one loop that hands their reports back in canonical order.

A tree pool (`Trees`) starts a round of one tree (`submit`) and later yields its report (`result`).
`canonical_reports` drives any pool in canonical order, round by round and tree by tree, and keeps the
pool's `lookahead` next tree rounds of that order started while the search waits for the current one:
none in this process (`LocalTrees` grows a round when its report is read, as a plain loop would), a
few on Ray, so the model server has the next reports' work to batch with the current one and is
never idle on a round trip, but no tree computes far ahead of what the search may read (the rounds a
stopped search never reads are the waste). Every pool hands the search the same reports in the same
order: the same seed gives the same plan on every back end. `run_jobs` is the other pattern, for jobs
that need no coordination while they run (the Preplan graph build's waypoint pairs): each job runs to
the end of its search in one call, reports come back as jobs finish.
"""

from __future__ import annotations

from collections import deque
from functools import partial
from typing import Any, Iterator, Protocol

from cmctd.diffusion.sampler import Sampler
from cmctd.runtime.tree_worker import TreeJob, TreeReport, TreeWorker

#: Tree rounds, in the search's reading order, a parallel pool keeps started beyond the one the search
#: waits for (more: larger batches; when the search stops, more rounds computed and never read).
LOOKAHEAD = 2


class Trees(Protocol):
    lookahead: int

    def submit(self, index: int, job: TreeJob, round_: int, iterations: int, run_id: int) -> Any: ...

    def result(self, handle: Any, index: int, round_: int) -> TreeReport: ...

    def run_jobs(self, jobs: list[TreeJob], iterations: int, run_id: int) -> Iterator[TreeReport]: ...

    def stop(self, run_id: int) -> None: ...


def canonical_reports(trees: Trees, jobs: list[TreeJob], rounds: int, iterations: int,
                      run_id: int) -> Iterator[TreeReport]:
    """The reports of `rounds` rounds of `iterations` iterations of every job's tree, round by round and
    tree by tree; a tree that reports `done` gets no further rounds."""
    done = [False] * len(jobs)

    def order() -> Iterator[tuple[int, int]]:
        for r in range(rounds):
            for i in range(len(jobs)):
                if not done[i]:
                    yield r, i

    upcoming = order()
    started: deque = deque()

    def top_up() -> None:
        while len(started) < 1 + trees.lookahead:
            item = next(upcoming, None)
            if item is None:
                return
            r, i = item
            started.append((r, i, trees.submit(i, jobs[i], r, iterations, run_id)))

    top_up()
    while started:
        r, i, handle = started.popleft()
        if done[i]:            # started ahead before the tree reported done: nothing to read
            top_up()
            continue
        report = trees.result(handle, i, r)
        done[i] = report.done
        top_up()
        yield report


class LocalTrees:
    """Every tree in this process, one `TreeWorker` each, sharing one sampler; a round runs when its
    report is read, so the trees grow in canonical order and a search that stops early costs nothing more."""

    lookahead = 0

    def __init__(self, sampler: Sampler):
        self.sampler = sampler
        self.workers: list[TreeWorker] = []

    def _worker(self, index: int) -> TreeWorker:
        while len(self.workers) <= index:
            self.workers.append(TreeWorker(self.sampler))
        return self.workers[index]

    def submit(self, index: int, job: TreeJob, round_: int, iterations: int, run_id: int):
        return partial(self._worker(index).grow, index, job, round_, iterations, run_id)

    def result(self, handle, index: int, round_: int) -> TreeReport:
        return handle()

    def run_jobs(self, jobs: list[TreeJob], iterations: int, run_id: int) -> Iterator[TreeReport]:
        worker = self._worker(0)
        for i, job in enumerate(jobs):
            yield worker.grow(i, job, 0, iterations, run_id)

    def stop(self, run_id: int) -> None:
        for worker in self.workers:
            worker.stop(run_id)
