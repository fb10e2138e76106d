"""The Ray tree pool: each tree in a tree actor, sampling through the model-server actor.

`RayTrees` is the `cmctd.runtime.trees.Trees` pool over tree-actor handles (anything with the `TreeWorker`
methods as remote calls): the tree round the search waits for and the next `LOOKAHEAD` of its reading
order run as remote calls, and the model server serves their calls in that order
(`SampleCall.priority`); a tree whose actor is gone for good reports `dead` and the search goes on
without it. `stop` reaches
the trees (their running calls return at once) and the model servers (the run's queued calls are
dropped). `RemoteSampler` is the `Sampler` a tree actor uses: a `sample_many` goes to the model server
in one round trip, its calls queued side by side and merged with other trees' calls. This module takes actor handles; it never creates actors
(the Ray back end in `cluster/` does).
"""

from __future__ import annotations

import time
from typing import Iterator

import numpy as np
import ray
from ray.exceptions import RayActorError

from cmctd.diffusion.sampler import SampleCall
from cmctd.runtime.tree_worker import TreeJob, TreeReport
from cmctd.runtime.trees import LOOKAHEAD



class RemoteSampler:
    """A `Sampler` over a model-server actor handle: the calls of one `sample_many` travel in one round
    trip (a tree's expansion slots, its rollouts' next plans) and are queued and batched one by one."""

    def __init__(self, server):
        self.server = server
        info = ray.get(server.info.remote())
        self.horizon = info["horizon"]
        self.frame_stack = info["frame_stack"]

    def sample_many(self, calls: list[SampleCall]) -> list[np.ndarray]:
        return ray.get(self.server.sample_many.remote(calls))


class RayTrees:
    def __init__(self, actors: list, servers: list = (), lookahead: int = LOOKAHEAD):
        self.actors = list(actors)
        self.servers = list(servers)
        self.lookahead = lookahead
        self._active: list = []

    def submit(self, index: int, job: TreeJob, round_: int, iterations: int, run_id: int):
        if index >= len(self.actors):
            raise ValueError(f"tree {index} asked for, {len(self.actors)} tree actors given")
        self._active = self.actors
        return self.actors[index].grow.remote(index, job, round_, iterations, run_id)

    def result(self, handle, index: int, round_: int) -> TreeReport:
        try:
            return ray.get(handle)
        except RayActorError:
            return TreeReport(index, round_, [], done=True, dead=True)

    def run_jobs(self, jobs: list[TreeJob], iterations: int, run_id: int) -> Iterator[TreeReport]:
        """Each job on the next free tree actor, to the end of its search; reports as jobs finish. A job
        whose actor died for good goes to another actor (twice at most)."""
        free = list(self.actors)
        self._active = list(self.actors)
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
                if tries[i] <= 2 and len(self.actors) > 1:
                    queue.append(i)
                else:
                    yield TreeReport(i, 0, [], done=True, dead=True)
                continue
            free.append(actor)
            yield report

    def stop(self, run_id: int) -> None:
        """Tell every tree of the run to stop (their queued and running calls return at once) and every
        model server to drop the run's queued calls."""
        for server in self.servers:
            server.cancel.remote(run_id)
        for tree in self._active:
            tree.stop.remote(run_id)


def run_id_now() -> int:
    """Run ids from the clock: they keep growing across restarts of the coordinator."""
    return time.time_ns()
