"""Planners by name for the CLI: `cmctd.planning.registry`' in-process ones plus the Distributed and the Preplan
Composer, whose trees run on the Ray back end (`cmctd.cluster.ray_backend`, default) or in
this process (`backend='inprocess'`).

The Ray actors of a maze (model-server replicas, one tree actor per origin, the coordinator) are
created by the planner's `prepare` (or at the first query) and reused by the next queries; `close()`
removes them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from cmctd.errors import UserError
from cmctd.planning.registry import PLANNERS, Planner, PlannerSettings, knowledge_of, make_planner, search_spec
from cmctd.search.waypoints import load_waypoints
from cmctd.runtime.backend import Backend, LocalBackend
from cmctd.runtime.distributed import DistributedComposer
from cmctd.runtime.graph_search import SearchSettings
from cmctd.runtime.trees import LOOKAHEAD

if TYPE_CHECKING:
    from cmctd.diffusion.model_server import ModelServer

BACKENDS = ("ray", "inprocess")
COMPOSER_NAMES = tuple(PLANNERS) + ("distributed", "preplan")
#: The visual envs' planners (`cmctd.visual.planners.VISUAL_PLANNERS`) and the graph composers.
VISUAL_COMPOSER_NAMES = ("online", "distributed", "preplan", "replan")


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


def check_planner_name(name: str) -> str:
    if name not in COMPOSER_NAMES:
        raise UserError(f"unknown planner {name!r}; choose one of: {', '.join(COMPOSER_NAMES)}")
    return name


def check_backend(name: str) -> str:
    if name not in BACKENDS:
        raise UserError(f"unknown backend {name!r}; choose one of: {', '.join(BACKENDS)}")
    return name


def make_backend(server: Callable[[], "ModelServer"], model, trees: int, options: RuntimeOptions, threads: int = 1,
                 coordinator: bool = True) -> Backend:
    """The back end `options` names: this process (a server over `model`), or Ray actors (`trees` tree
    actors, model servers built by `server`, a picklable factory; started by `prepare` or at the first
    query)."""
    if check_backend(options.backend) == "inprocess":
        from cmctd.diffusion.model_server import ModelServer

        return LocalBackend(ModelServer(model))
    from cmctd.cluster.ray_backend import RayBackend

    return RayBackend(server, trees, address=options.address, threads=threads,
                      coordinator=coordinator, lookahead=options.lookahead)


def maze_server(maze: str, checkpoint: Path | None) -> Callable[[], "ModelServer"]:
    """The model-server factory of a PointMaze planner (`cmctd.diffusion.model_server.load_server`)."""
    from cmctd.diffusion.model_server import load_server

    return partial(load_server, maze, checkpoint)


def make_composer(name: str, maze: str, settings: PlannerSettings, options: RuntimeOptions = RuntimeOptions(),
                  threads: int = 1) -> Planner:
    """Planner `name` for `maze`; the graph composers on the back end `options` names."""
    check_planner_name(name)
    knowledge = knowledge_of(maze, settings)      # a bad knowledge file fails here, before any actor starts
    if name not in ("distributed", "preplan"):
        return make_planner(name, maze, settings, knowledge)
    from cmctd.diffusion.model import load_model

    model = load_model(maze, settings.checkpoint)    # a bad checkpoint fails here, before any actor starts
    spec = search_spec(maze, settings)
    if name == "distributed":
        waypoints = load_waypoints(maze)
        backend = make_backend(maze_server(maze, settings.checkpoint), model, len(waypoints) + 1, options, threads)
        return DistributedComposer(backend, waypoints, spec, knowledge, options.dc, shortcut=settings.shortcut)
    from cmctd.runtime.preplan import PreplanComposer

    graph = complete_graph(maze, model, knowledge, options, f"--maze {maze}")
    # the paper's query links the start and the goal to every waypoint; ours to the nearest few
    neighbours = len(graph.waypoints) if knowledge.mode == "paper" else options.neighbours
    backend = make_backend(maze_server(maze, settings.checkpoint), model, 2 * neighbours + 1, options, threads)
    return PreplanComposer(backend, graph, spec, model.horizon, knowledge, options.query, neighbours=neighbours,
                           shortcut=settings.shortcut)


def complete_graph(world: str, model, knowledge, options: RuntimeOptions, flag: str):
    """The built plan graph of `world` for `model` and `knowledge` (`options.graph`, else the default
    file); an unfinished or foreign one is one `UserError` naming the build command (`flag`: its world)."""
    from cmctd.search import graph_file

    path = graph_file.find(world, options.graph, knowledge.mode, flag)
    graph = graph_file.read(path, world, model.content_hash)
    check_graph_knowledge(graph, knowledge, path)
    if not graph.complete:
        raise UserError(f"graph file {path} holds {len(graph.done)} of {len(graph.pairs)} pairs (an interrupted "
                        f"build); finish it with `cmctd-cluster build-graph {flag} --out {path}`")
    return graph


def make_visual_composer(name: str, setup, settings: PlannerSettings, options: RuntimeOptions = RuntimeOptions(),
                         threads: int = 1) -> Planner:
    """Visual planner `name` (`cmctd.visual.planners`), the graph composers on the back end `options`
    names: trees from the waypoints beside the knowledge file (states of the vision checkpoint), and, as
    the visual Online Composer, a run that ends short searches again from where the agent stopped."""
    from cmctd.visual.files import load_visual_waypoints
    from cmctd.visual.planners import load_visual_server, make_visual_planner, visual_search_spec

    if name not in VISUAL_COMPOSER_NAMES:
        raise UserError(f"unknown visual planner {name!r}; choose one of: {', '.join(VISUAL_COMPOSER_NAMES)}")
    if name not in ("distributed", "preplan"):
        return make_visual_planner(name, setup, settings)
    world, knowledge, model = setup.world, setup.knowledge, setup.model
    spec = visual_search_spec(setup, settings)
    server = partial(load_visual_server, world.name, setup.files)
    if name == "distributed":
        waypoints = load_visual_waypoints(world, setup.vision, setup.files.knowledge)
        backend = make_backend(server, model, len(waypoints) + 1, options, threads)
        return DistributedComposer(backend, waypoints, spec, knowledge, options.dc, shortcut=False, retry=True)
    from cmctd.runtime.preplan import PreplanComposer

    graph = complete_graph(world.name, model, knowledge, options, f"--env {world.name}")
    neighbours = min(options.neighbours, len(graph.waypoints))
    backend = make_backend(server, model, 2 * neighbours + 1, options, threads)
    return PreplanComposer(backend, graph, spec, model.horizon, knowledge, options.query, neighbours=neighbours,
                           shortcut=False, retry=True)


def check_graph_knowledge(graph, knowledge, path) -> None:
    """A plan graph is used only with the knowledge it was built with (its edges were judged by it)."""
    built = graph.settings.get("knowledge", "map")
    if built != knowledge.mode or graph.settings.get("knowledge_key", knowledge.key) != knowledge.key:
        raise UserError(f"graph file {path} was built with {built} knowledge "
                        f"({graph.settings.get('knowledge_key', 'no key')}), not this {knowledge.mode} knowledge "
                        f"({knowledge.key}); rebuild it with `cmctd-cluster build-graph --maze {knowledge.maze} "
                        f"--knowledge {knowledge.mode}`")
