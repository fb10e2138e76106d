"""The Ray back end of the execution seam (`cmctd.runtime.backend.Backend`): it owns its actors.

`prepare` connects (`connect`, given by the layer above: `cmctd.cluster.connection`) and starts, placed
by `placement` (`cmctd.cluster.placement.plan_placement` over the cluster's resources), the model-server
replicas (built from `factory`, a picklable callable returning a `Sampler`), `trees` tree actors and,
unless `coordinator=False` (a graph build drives its trees from the driver), the coordinator actor that
runs each graph search. A search or a job list before `prepare` starts them first. `close` waits for
the trees' stopped calls to return (seconds at most) and removes every actor.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Iterator

from cmctd.runtime.graph_search import GraphSearchJob, SearchOutcome
from cmctd.runtime.tree_worker import TreeJob, TreeReport
from cmctd.runtime.trees import LOOKAHEAD


@dataclass(frozen=True)
class StartupTimes:
    """Seconds from the start of `prepare`: connected, the model server(s) answering (model loaded),
    and each tree actor's first answer, in the order they came up."""

    connected_s: float
    servers_up_s: float
    trees_up_s: tuple[float, ...]


class RayBackend:
    def __init__(self, factory: Callable, trees: int, *, connect: Callable[[], str], placement: Callable[[dict], object],
                 threads: int = 1, coordinator: bool = True, lookahead: int = LOOKAHEAD):
        self.factory, self.tree_count, self.threads = factory, trees, threads
        self.connect, self.placement = connect, placement
        self.with_coordinator = coordinator
        self.lookahead = lookahead
        self.servers: list = []
        self.trees: list = []
        self.coordinator = None
        self.started = False
        self.run_id = 0
        self.startup: StartupTimes | None = None
        self.description = "Ray (not started)"

    def prepare(self) -> None:
        if self.started:
            return
        # Ray and the actor modules load only when a Ray back end starts (in-process runs never import Ray)
        import ray

        from cmctd.actors.coordinator import CoordinatorActor
        from cmctd.actors.model_server import ModelServerActor
        from cmctd.actors.tree_actor import TreeActor

        t0 = time.perf_counter()
        where = self.connect()
        connected = time.perf_counter() - t0
        placement = self.placement(ray.cluster_resources())
        self.servers = [ModelServerActor.options(**opt).remote(self.factory, self.threads)
                        for opt in placement.servers]
        self.trees = [TreeActor.options(**placement.tree).remote(self.servers[i % len(self.servers)])
                      for i in range(self.tree_count)]
        if self.with_coordinator:
            self.coordinator = CoordinatorActor.options(**placement.coordinator).remote(self.trees, self.servers,
                                                                                     self.lookahead)
        servers = {s.info.remote() for s in self.servers}
        pending, servers_up, trees_up = list(servers) + [t.where.remote() for t in self.trees], 0.0, []
        while pending:                                     # all up before the first query is timed
            ready, pending = ray.wait(pending, num_returns=1)
            if ready[0] in servers:
                servers_up = time.perf_counter() - t0
            else:
                trees_up.append(time.perf_counter() - t0)
        self.startup = StartupTimes(connected, servers_up, tuple(trees_up))
        self.started = True
        started = ", coordinator" if self.with_coordinator else ""
        self.description = (f"{where}; {len(self.trees)} tree actors, {len(self.servers)} model server(s)"
                            f"{started}: started in {time.perf_counter() - t0:.1f} s")

    def search(self, job: GraphSearchJob) -> SearchOutcome:
        import ray

        self.prepare()
        if self.coordinator is None:
            raise RuntimeError("this Ray back end was started without a coordinator (coordinator=False)")
        return ray.get(self.coordinator.search.remote(job))

    def run_jobs(self, jobs: list[TreeJob], iterations: int) -> Iterator[TreeReport]:
        from cmctd.actors.ray_trees import RayTrees, run_id_now

        self.prepare()
        self.run_id = run_id_now()
        return RayTrees(self.trees, self.servers).run_jobs(jobs, iterations, self.run_id)

    def stats(self) -> list[dict]:
        import ray

        return ray.get([s.stats.remote() for s in self.servers]) if self.started else []

    def close(self) -> None:
        if not self.started:
            return
        import ray

        waits = [tree.stop.remote(self.run_id) for tree in self.trees]
        if self.coordinator is not None:
            waits.append(self.coordinator.stop.remote())
        waits += [t.idle.remote() for t in self.trees]     # answered once the trees' stopped calls returned
        ray.wait(waits, num_returns=len(waits), timeout=30)
        for actor in [self.coordinator, *self.trees, *self.servers]:
            if actor is not None:
                ray.kill(actor)
        self.servers, self.trees, self.coordinator, self.started = [], [], None, False
        self.description = "Ray (closed)"
