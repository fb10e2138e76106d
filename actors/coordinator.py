"""The coordinator actor: keeps the connectivity graph, runs synthesis, stops the trees.

It runs `cmctd.runtime.graph_search.run_search` over a `RayTrees` pool of the tree actors it was given, so
the graph composers' logic is the in-process one. `stop()` (from the driver, e.g. on Ctrl-C) ends the
running search; it runs beside `search` (two threads), and run ids keep a stale stop from ending the
next search.
"""

from __future__ import annotations

import os

import ray

from cmctd.runtime.graph_search import GraphSearchJob, SearchOutcome, run_search
from cmctd.actors.ray_trees import RayTrees, run_id_now
from cmctd.runtime.trees import LOOKAHEAD


@ray.remote(max_concurrency=2)
class CoordinatorActor:
    def __init__(self, trees: list, servers: list = (), lookahead: int = LOOKAHEAD):
        self.trees = RayTrees(trees, servers, lookahead)
        self.run_id = 0
        self.stopped = -1

    def search(self, job: GraphSearchJob) -> SearchOutcome:
        self.run_id = run_id = run_id_now()
        return run_search(job, self.trees, run_id, should_stop=lambda: self.stopped >= run_id)

    def where(self) -> dict:
        return {"pid": os.getpid(), "node": ray.get_runtime_context().get_node_id()}

    def stop(self) -> None:
        self.stopped = self.run_id
        self.trees.stop(self.run_id)
