"""The execution seam: how a composer's trees are grown, behind one small interface.

A `Backend` grows a list of `TreeJob`s round by round (K iterations per tree per round) and yields
their `TreeReport`s in canonical order, round by round and tree by tree, whatever order the work
finished in. Composer logic written against it (`runtime.distributed`, the Preplan graph build) therefore
makes the same decisions on every back end, so the same seed gives the same plan. `stop(run_id)` ends
the trees' work in flight. `run_jobs` is the other pattern, for jobs that need no coordination while
they run (the Preplan graph build's waypoint pairs): each job runs to the end of its search in one call,
and reports come back as jobs finish. `InProcessBackend` runs the trees one after another in this
process; the Ray back end (`runtime.ray_backend`) runs each tree in an actor.
"""

from __future__ import annotations

from typing import Iterator, Protocol

from cmctd.sampler import Sampler
from runtime.tree_worker import TreeJob, TreeReport, TreeWorker


class Backend(Protocol):
    def reports(self, jobs: list[TreeJob], rounds: int, iterations: int, run_id: int) -> Iterator[TreeReport]: ...

    def run_jobs(self, jobs: list[TreeJob], iterations: int, run_id: int) -> Iterator[TreeReport]: ...

    def stop(self, run_id: int) -> None: ...


class InProcessBackend:
    """Every tree in this process, sharing one sampler (a `ModelServer` batches each tree's calls)."""

    def __init__(self, sampler: Sampler):
        self.sampler = sampler
        self.workers: list[TreeWorker] = []

    def reports(self, jobs: list[TreeJob], rounds: int, iterations: int, run_id: int) -> Iterator[TreeReport]:
        while len(self.workers) < len(jobs):
            self.workers.append(TreeWorker(self.sampler))
        done = [False] * len(jobs)
        for r in range(rounds):
            for i, job in enumerate(jobs):
                if done[i]:
                    continue
                report = self.workers[i].grow(i, job, r, iterations, run_id)
                done[i] = report.done
                yield report
            if all(done):
                return

    def run_jobs(self, jobs: list[TreeJob], iterations: int, run_id: int) -> Iterator[TreeReport]:
        if not self.workers:
            self.workers.append(TreeWorker(self.sampler))
        for i, job in enumerate(jobs):
            yield self.workers[0].grow(i, job, 0, iterations, run_id)

    def stop(self, run_id: int) -> None:
        for worker in self.workers:
            worker.stop(run_id)
