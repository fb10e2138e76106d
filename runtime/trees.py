"""Where a search's trees grow, and the one loop that hands their reports back in canonical order.

A tree pool (`Trees`) starts a round of one tree (`submit`), hears which report the search waits for
(`reading`) and yields it (`result`);
`canonical_reports` drives any pool round by round and tree by tree, keeping `lookahead` rounds of each
tree started ahead of the one being read, so a pool that works in parallel never idles while the
search reads, and every pool hands the search the same reports in the same order: the same seed gives
the same plan on every back end. `LocalTrees` grows each tree in this process when its report is
read; the Ray pool (`cmctd.runtime.ray_trees`) keeps each tree in an actor. `run_jobs` is the other pattern,
for jobs that need no coordination while they run (the Preplan graph build's waypoint pairs): each job
runs to the end of its search in one call, reports come back as jobs finish.
"""

from __future__ import annotations

from functools import partial
from typing import Any, Iterator, Protocol

from cmctd.sampler import Sampler
from cmctd.runtime.tree_worker import TreeJob, TreeReport, TreeWorker


#: Rounds a parallel pool runs a tree ahead of the round the search reads (1: only the round being
#: read, so no work is spent on rounds the search may never ask for).
LOOKAHEAD = 1
#: Trees past the one the search waits for whose calls a model server may serve meanwhile (their
#: reports are read next; a wider window makes larger batches and, when the search stops, more waste).
READ_WINDOW = 2


class Trees(Protocol):
    lookahead: int

    def submit(self, index: int, job: TreeJob, round_: int, iterations: int, run_id: int) -> Any: ...

    def result(self, handle: Any, index: int, round_: int) -> TreeReport: ...

    def run_jobs(self, jobs: list[TreeJob], iterations: int, run_id: int) -> Iterator[TreeReport]: ...

    def reading(self, index: int, round_: int, run_id: int) -> None: ...

    def stop(self, run_id: int) -> None: ...


def canonical_reports(trees: Trees, jobs: list[TreeJob], rounds: int, iterations: int,
                      run_id: int) -> Iterator[TreeReport]:
    """The reports of `rounds` rounds of `iterations` iterations of every job's tree, round by round and
    tree by tree; a tree that reports `done` gets no further rounds."""
    handles = {}
    trees.reading(0, 0, run_id)
    for r in range(min(trees.lookahead, rounds)):
        for i, job in enumerate(jobs):
            handles[i, r] = trees.submit(i, job, r, iterations, run_id)
    done = [False] * len(jobs)
    for r in range(rounds):
        for i, job in enumerate(jobs):
            if done[i]:
                continue
            trees.reading(i, r, run_id)
            report = trees.result(handles.pop((i, r)), i, r)
            done[i] = report.done
            if not report.done and r + trees.lookahead < rounds:
                handles[i, r + trees.lookahead] = trees.submit(i, job, r + trees.lookahead, iterations, run_id)
            yield report
        if all(done):
            return


class LocalTrees:
    """Every tree in this process, one `TreeWorker` each, sharing one sampler; a round runs when its
    report is read, so the trees grow in canonical order and a search that stops early costs nothing more."""

    lookahead = 1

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

    def reading(self, index: int, round_: int, run_id: int) -> None:
        """Nothing to tell: a round runs when it is read."""

    def run_jobs(self, jobs: list[TreeJob], iterations: int, run_id: int) -> Iterator[TreeReport]:
        worker = self._worker(0)
        for i, job in enumerate(jobs):
            yield worker.grow(i, job, 0, iterations, run_id)

    def stop(self, run_id: int) -> None:
        for worker in self.workers:
            worker.stop(run_id)
