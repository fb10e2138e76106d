"""A tree actor: one search tree (a `cmctd.runtime.tree_worker.TreeWorker`) in its own process.

`grow` calls run one at a time in order; `stop` and `pid` run in a separate concurrency group, so a
stop reaches a tree that is busy growing. The worker samples through the model-server actor.
"""

from __future__ import annotations

import os

import ray

from cmctd.actors.ray_trees import RemoteSampler
from cmctd.runtime.tree_worker import TreeJob, TreeReport, TreeWorker


@ray.remote(concurrency_groups={"control": 1})
class TreeActor:
    def __init__(self, server):
        self.worker = TreeWorker(RemoteSampler(server))

    def grow(self, index: int, job: TreeJob, round_: int, iterations: int, run_id: int) -> TreeReport:
        return self.worker.grow(index, job, round_, iterations, run_id)

    def idle(self) -> None:
        """Returns once every `grow` queued before it has finished (for a clean shutdown)."""

    @ray.method(concurrency_group="control")
    def stop(self, run_id: int) -> None:
        self.worker.stop(run_id)

    @ray.method(concurrency_group="control")
    def where(self) -> dict:
        """This actor's process and node (for tests, fault injection and placement checks)."""
        return {"pid": os.getpid(), "node": ray.get_runtime_context().get_node_id()}
