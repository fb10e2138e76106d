"""Planners by name for the CLI, for every family: the registry's in-process planners
(`cmctd.planning.registry`) plus the Distributed and the Preplan Composer, whose trees run on the Ray
back end (`cmctd.actors.ray_backend`, default) or in this process (`backend='inprocess'`).

The Ray actors of a world (model-server replicas, one tree actor per origin, the coordinator) are
created by the planner's `prepare` (or at the first query) and reused by the next queries; `close()`
removes them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Callable

from cmctd.actors.ray_backend import RayBackend
from cmctd.cluster.connection import connect
from cmctd.cluster.placement import plan_placement
from cmctd.diffusion.model_server import ModelServer
from cmctd.errors import UserError
from cmctd.planning.family import Setup
from cmctd.planning.planner import Planner
from cmctd.planning.registry import GRAPH_COMPOSERS, check_planner, make_planner, search_spec, shortcut
from cmctd.planning.settings import PlannerSettings
from cmctd.runtime.backend import Backend, LocalBackend
from cmctd.runtime.distributed import DistributedComposer
from cmctd.runtime.graph_search import SearchSettings
from cmctd.runtime.preplan import PreplanComposer
from cmctd.runtime.trees import LOOKAHEAD
from cmctd.search import graph_file

BACKENDS = ("ray", "inprocess")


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
    lookahead: int = LOOKAHEAD


def check_backend(name: str) -> str:
    if name not in BACKENDS:
        raise UserError(f"unknown backend {name!r}; choose one of: {', '.join(BACKENDS)}")
    return name


def make_backend(server: Callable[[], ModelServer], model, trees: int, options: RuntimeOptions, threads: int = 1,
                 coordinator: bool = True) -> Backend:
    """The back end `options` names: this process (a server over `model`), or Ray actors (`trees` tree
    actors, model servers built by `server`, a picklable factory; started by `prepare` or at the first
    query), connected and placed by this layer."""
    if check_backend(options.backend) == "inprocess":
        return LocalBackend(ModelServer(model))
    return ray_backend(server, trees, options.address, threads=threads, coordinator=coordinator,
                       lookahead=options.lookahead)


def ray_backend(server: Callable, trees: int, address: str | None = None, **kw) -> RayBackend:
    """A Ray back end that connects to `address` (None: $RAY_ADDRESS, else an embedded Ray) and places
    its actors by the cluster's resources."""
    return RayBackend(server, trees, connect=partial(connect, address), placement=plan_placement, **kw)


def make_composer(name: str, setup: Setup, settings: PlannerSettings, options: RuntimeOptions = RuntimeOptions(),
                  threads: int = 1) -> Planner:
    """Planner `name` for `setup`'s world; the graph composers on the back end `options` names (their
    trees retry from where a run stopped where the family's planners do)."""
    check_planner(name, setup)
    if name not in GRAPH_COMPOSERS:
        return make_planner(name, setup, settings)
    knowledge, model = setup.knowledge, setup.model
    spec = search_spec(setup, settings)
    cut, retry = shortcut(setup, settings), setup.defaults.retry
    if name == "distributed":
        waypoints = setup.family.waypoints(setup)
        backend = make_backend(setup.server, model, len(waypoints) + 1, options, threads)
        return DistributedComposer(backend, waypoints, spec, knowledge, options.dc, shortcut=cut, retry=retry)
    graph = complete_graph(setup, options)
    # the paper's query links the start and the goal to every waypoint; ours to the nearest few
    n = len(graph.waypoints)
    neighbours = n if knowledge.paper_agent else min(options.neighbours, n)
    backend = make_backend(setup.server, model, 2 * neighbours + 1, options, threads)
    return PreplanComposer(backend, graph, spec, model.horizon, knowledge, options.query, neighbours=neighbours,
                           shortcut=cut, retry=retry)


def complete_graph(setup: Setup, options: RuntimeOptions):
    """The built plan graph of `setup`'s world for its model and knowledge (`options.graph`, else the
    default file); an unfinished or foreign one is one `UserError` naming the build command."""
    knowledge, flag = setup.knowledge, f"--env {setup.name}"
    path = graph_file.find(knowledge.world_name, options.graph, knowledge.mode, flag)
    graph = graph_file.read(path, knowledge.world_name, setup.model.content_hash)
    check_graph_knowledge(graph, knowledge, path, flag)
    if not graph.complete:
        raise UserError(f"graph file {path} holds {len(graph.done)} of {len(graph.pairs)} pairs (an interrupted "
                        f"build); finish it with `cmctd-cluster build-graph {flag} --out {path}`")
    return graph


def check_graph_knowledge(graph, knowledge, path, flag: str) -> None:
    """A plan graph is used only with the knowledge it was built with (its edges were judged by it)."""
    built = graph.settings.get("knowledge", "map")
    if built != knowledge.mode or graph.settings.get("knowledge_key", knowledge.key) != knowledge.key:
        raise UserError(f"graph file {path} was built with {built} knowledge "
                        f"({graph.settings.get('knowledge_key', 'no key')}), not this {knowledge.mode} knowledge "
                        f"({knowledge.key}); rebuild it with `cmctd-cluster build-graph {flag} "
                        f"--knowledge {knowledge.mode}`")
