"""The Ray back end of the seam: trees in actors, sampling through the model-server actor.

`RayBackend` drives tree actors (anything with the `TreeWorker` methods as remote calls): every tree
keeps `LOOKAHEAD` rounds queued, so no tree idles while the reports are consumed in canonical order; a
tree whose actor is gone for good reports `dead` and the search goes on without it. `RemoteSampler` is
the `Sampler` a tree actor uses: each call of a `sample_many` goes to the model server at once, so a
tree's calls are in flight side by side and the server merges them with other trees' calls.
`RayRuntime` runs a whole graph search inside the coordinator actor. This module takes
actor handles; it never creates actors (that is `cluster/`'s placement job).
"""

from __future__ import annotations

import time
from typing import Iterator

import numpy as np
import ray
from ray.exceptions import RayActorError

from cmctd.sampler import SampleCall
from runtime.graph_search import GraphSearchJob, SearchOutcome
from runtime.tree_worker import TreeJob, TreeReport

LOOKAHEAD = 2


class RemoteSampler:
    """A `Sampler` over a model-server actor handle."""

    def __init__(self, server):
        self.server = server
        info = ray.get(server.info.remote())
        self.horizon = info["horizon"]
        self.frame_stack = info["frame_stack"]

    def sample_many(self, calls: list[SampleCall]) -> list[np.ndarray]:
        return ray.get([self.server.sample.remote(c) for c in calls])


class RayBackend:
    def __init__(self, trees: list):
        self.trees = list(trees)
        self._active: list = []

    def reports(self, jobs: list[TreeJob], rounds: int, iterations: int, run_id: int) -> Iterator[TreeReport]:
        if len(jobs) > len(self.trees):
            raise ValueError(f"{len(jobs)} trees asked for, {len(self.trees)} tree actors given")
        trees = self.trees[: len(jobs)]
        self._active = trees
        futures = {}

        def submit(i: int, r: int) -> None:
            futures[i, r] = trees[i].grow.remote(i, jobs[i], r, iterations, run_id)

        for r in range(min(LOOKAHEAD, rounds)):
            for i in range(len(jobs)):
                submit(i, r)
        done = [False] * len(jobs)
        for r in range(rounds):
            for i in range(len(jobs)):
                if done[i]:
                    continue
                try:
                    report = ray.get(futures.pop((i, r)))
                except RayActorError:
                    report = TreeReport(i, r, [], done=True, dead=True)
                done[i] = report.done
                if not report.done and r + LOOKAHEAD < rounds:
                    submit(i, r + LOOKAHEAD)
                yield report
            if all(done):
                return

    def run_jobs(self, jobs: list[TreeJob], iterations: int, run_id: int) -> Iterator[TreeReport]:
        """Each job on the next free tree actor, to the end of its search; reports as jobs finish. A job
        whose actor died for good goes to another actor (twice at most)."""
        free = list(self.trees)
        self._active = list(self.trees)
        queue = list(range(len(jobs)))
        tries = [0] * len(jobs)
        pending: dict = {}
        while queue or pending:
            while queue and free:
                i = queue.pop(0)
                actor = free.pop(0)
                pending[actor.grow.remote(i, jobs[i], 0, iterations, run_id)] = (i, actor)
            ready, _ = ray.wait(list(pending), num_returns=1)
            i, actor = pending.pop(ready[0])
            try:
                report = ray.get(ready[0])
            except RayActorError:
                tries[i] += 1
                if tries[i] <= 2 and len(self.trees) > 1:
                    queue.append(i)
                else:
                    yield TreeReport(i, 0, [], done=True, dead=True)
                continue
            free.append(actor)
            yield report

    def stop(self, run_id: int) -> None:
        """Tell every tree of the run to stop (their queued and running calls return at once)."""
        for tree in self._active:
            tree.stop.remote(run_id)


class RayRuntime:
    """Graph searches run by the coordinator actor (`actors.coordinator`)."""

    def __init__(self, coordinator, servers: list):
        self.coordinator = coordinator
        self.servers = servers

    def search(self, job: GraphSearchJob) -> SearchOutcome:
        return ray.get(self.coordinator.search.remote(job))

    def server_stats(self) -> list[dict]:
        return ray.get([s.stats.remote() for s in self.servers])


def run_id_now() -> int:
    """Run ids from the clock: they keep growing across restarts of the coordinator."""
    return time.time_ns()
