"""Planners by name for the CLI: `cmctd.planners`' in-process ones plus the Distributed Composer,
whose trees run on Ray actors (default) or in this process (`backend='inprocess'`).

The Ray actors of a maze (model-server replicas, one tree actor per origin, the coordinator) are
created at the first query and reused by the next ones; `close()` removes them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from pathlib import Path

from cmctd.errors import UserError
from cmctd.planners import PLANNERS, Planner, PlannerSettings, knowledge_of, make_planner, search_spec
from cmctd.waypoints import load_waypoints
from runtime.distributed import DistributedComposer
from runtime.graph_search import SearchSettings

BACKENDS = ("ray", "inprocess")
COMPOSER_NAMES = tuple(PLANNERS) + ("distributed", "preplan")


@dataclass(frozen=True)
class RuntimeOptions:
    """Where graph composers run (back end, Ray address) and their search settings; for the Preplan
    Composer also the graph file and how many waypoints near the start and the goal its query links."""

    backend: str = "ray"
    address: str | None = None
    dc: SearchSettings = SearchSettings()
    graph: Path | None = None
    neighbours: int = 4
    query: SearchSettings = SearchSettings(iterations=20, per_call=1)


def check_planner_name(name: str) -> str:
    if name not in COMPOSER_NAMES:
        raise UserError(f"unknown planner {name!r}; choose one of: {', '.join(COMPOSER_NAMES)}")
    return name


class RayActors:
    """The actors of a graph composer, placed by `cluster.placement`: model-server replicas built from
    `factory` (a picklable callable returning a `Sampler`), `trees` tree actors, and the coordinator
    unless `coordinator=False` (a graph build drives its trees from the driver)."""

    def __init__(self, factory, trees: int, threads: int = 1, coordinator: bool = True):
        import ray

        from actors.coordinator import CoordinatorActor
        from actors.model_server import ModelServerActor
        from actors.tree_actor import TreeActor
        from cluster.placement import plan_placement
        from runtime.ray_backend import RayRuntime

        placement = plan_placement(ray.cluster_resources())
        self.servers = [ModelServerActor.options(**opt).remote(factory, threads) for opt in placement.servers]
        self.trees = [TreeActor.options(**placement.tree).remote(self.servers[i % len(self.servers)])
                      for i in range(trees)]
        self.coordinator = (CoordinatorActor.options(**placement.coordinator).remote(self.trees)
                            if coordinator else None)
        ray.get([t.where.remote() for t in self.trees])      # all up before the first query is timed
        self.runtime = RayRuntime(self.coordinator, self.servers) if coordinator else None

    def close(self) -> None:
        """Wait for the trees' stopped calls to return (seconds at most), then remove every actor."""
        import ray

        ray.wait([t.idle.remote() for t in self.trees], num_returns=len(self.trees), timeout=30)
        for actor in [self.coordinator, *self.trees, *self.servers]:
            if actor is not None:
                ray.kill(actor)


def start_actors(address: str | None, factory, trees: int, threads: int = 1,
                 coordinator: bool = True) -> tuple[RayActors, str]:
    """Connect (`cluster.connection`), start the actors; returns them and a line saying where and how long."""
    import time

    from cluster.connection import connect

    t0 = time.perf_counter()
    where = connect(address)
    actors = RayActors(factory, trees, threads, coordinator)
    started = ", coordinator" if coordinator else ""
    return actors, (f"{where}; {len(actors.trees)} tree actors, {len(actors.servers)} model server(s){started}: "
                    f"started in {time.perf_counter() - t0:.1f} s")


def check_backend(name: str) -> str:
    if name not in BACKENDS:
        raise UserError(f"unknown backend {name!r}; choose one of: {', '.join(BACKENDS)}")
    return name


class LazyRayRuntime:
    """A `Runtime` whose actors are created at the first search (and removed by `close`)."""

    def __init__(self, maze: str, checkpoint, trees: int, address: str | None, threads: int):
        from cmctd.model_server import load_server

        self.args = (partial(load_server, maze, checkpoint), trees, threads)
        self.address = address
        self.actors: RayActors | None = None
        self.description = "Ray (not started)"

    def prepare(self) -> None:
        """Connect and start the actors (done before the first query is timed)."""
        if self.actors is None:
            self.actors, self.description = start_actors(self.address, *self.args)

    def search(self, job):
        self.prepare()
        return self.actors.runtime.search(job)

    def server_stats(self) -> list[dict]:
        return self.actors.runtime.server_stats() if self.actors else []

    def close(self) -> None:
        if self.actors is not None:
            self.actors.close()
            self.actors = None


def make_runtime(maze: str, model, checkpoint, trees: int, options: RuntimeOptions, threads: int = 1):
    """A graph-search runtime: in this process, or Ray actors (created at the first query)."""
    if check_backend(options.backend) == "inprocess":
        from cmctd.model_server import ModelServer
        from runtime.graph_search import InProcessRuntime

        return InProcessRuntime(ModelServer(model))
    return LazyRayRuntime(maze, checkpoint, trees, options.address, threads)


def make_composer(name: str, maze: str, settings: PlannerSettings, options: RuntimeOptions = RuntimeOptions(),
                  threads: int = 1) -> Planner:
    """Planner `name` for `maze`; the graph composers on the back end `options` names."""
    check_planner_name(name)
    knowledge = knowledge_of(maze, settings)      # a bad knowledge file fails here, before any actor starts
    if name not in ("distributed", "preplan"):
        return make_planner(name, maze, settings, knowledge)
    from cmctd.model import load_model

    model = load_model(maze, settings.checkpoint)    # a bad checkpoint fails here, before any actor starts
    spec = search_spec(maze, settings)
    if name == "distributed":
        waypoints = load_waypoints(maze)
        runtime = make_runtime(maze, model, settings.checkpoint, len(waypoints) + 1, options, threads)
        return DistributedComposer(runtime, waypoints, spec, knowledge, options.dc, shortcut=settings.shortcut)
    from cmctd import graph_file
    from runtime.preplan import PreplanComposer

    path = graph_file.find(maze, options.graph, knowledge.mode)
    graph = graph_file.read(path, maze, model.content_hash)
    check_graph_knowledge(graph, knowledge, path)
    if not graph.complete:
        raise UserError(f"graph file {path} holds {len(graph.done)} of {len(graph.pairs)} pairs (an interrupted "
                        f"build); finish it with `cmctd-cluster build-graph --maze {maze} --out {path}`")
    # the paper's query links the start and the goal to every waypoint; ours to the nearest few
    neighbours = len(graph.waypoints) if knowledge.mode == "paper" else options.neighbours
    runtime = make_runtime(maze, model, settings.checkpoint, 2 * neighbours + 1, options, threads)
    return PreplanComposer(runtime, graph, spec, model.horizon, knowledge, options.query, neighbours=neighbours,
                           shortcut=settings.shortcut)


def check_graph_knowledge(graph, knowledge, path) -> None:
    """A plan graph is used only with the knowledge it was built with (its edges were judged by it)."""
    built = graph.settings.get("knowledge", "map")
    if built != knowledge.mode or graph.settings.get("knowledge_key", knowledge.key) != knowledge.key:
        raise UserError(f"graph file {path} was built with {built} knowledge "
                        f"({graph.settings.get('knowledge_key', 'no key')}), not this {knowledge.mode} knowledge "
                        f"({knowledge.key}); rebuild it with `cmctd-cluster build-graph --maze {knowledge.maze} "
                        f"--knowledge {knowledge.mode}`")
