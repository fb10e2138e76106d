"""The Preplan Composer (paper §3.3, appendix D "Building Plan Graph" and "PC-Inference").

Offline, one Online Composer tree per waypoint pair (i, j) grows from waypoint i with position guidance
toward waypoint j (paper eq. 6); every plan it grows that passes another waypoint within ε adds that
edge too, and (PointMaze being reversible) the reversed edge. Pairs: the paper tries all of them; we
grow one order of each pair (edges are reversible), only pairs whose distance at top speed fits
the per-edge concatenation limit (an edge tree cannot reach beyond it), and of those only pairs with no
other waypoint on their way (that pair's route is the two shorter edges); distances are what the
planner knows (`cmctd.pointmaze.knowledge`: through the free space estimated from the dataset by default; the
paper mode, which knows none, grows every pair, as the paper does). The graph goes to a
msgpack file (`cmctd.search.graph_file`) pair by pair, so a build resumes where it stopped.

A query adds the start and the goal as nodes and grows a few trees on the back end: start -> goal,
start -> the waypoints nearest the start, and the waypoints nearest the goal -> goal (the paper grows
one per waypoint, as the paper mode does; we restrict to the nearest by known distance). Then the
shared graph search (`cmctd.runtime.graph_search`) synthesises the shortest stitched plan and stops as soon as it fits L.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from cmctd.search import graph_file
from cmctd.search.connectivity import ConnectivityGraph, Edge
from cmctd.errors import UserError
from cmctd.planning.episode import Episode
from cmctd.search.graph_file import PlanGraph
from cmctd.search.knowledge import WorldKnowledge
from cmctd.search.knowledge import GOAL_TOLERANCE
from cmctd.search.tree import SearchSpec
from cmctd.runtime.backend import Backend
from cmctd.runtime.distributed import GraphComposer, tree_seed
from cmctd.runtime.graph_search import GraphSearchJob, SearchSettings
from cmctd.runtime.tree_worker import SearchStats, TreeJob



@dataclass(frozen=True)
class BuildSettings:
    """iterations / max_concat: each edge tree's search cap and depth; pairs: which waypoint pairs get a
    tree (`waypoint_pairs`); epsilon: the connection distance; seed: the trees' seeds."""

    iterations: int
    max_concat: int
    pairs: str = "neighbours"
    epsilon: float = GOAL_TOLERANCE
    seed: int = 0

    @classmethod
    def of(cls, limits: tuple[int, int], **kw) -> "BuildSettings":
        """`limits` (iterations, concatenations: a family's `PlannerDefaults.edge_limits`, the paper's
        per-edge limits) unless `iterations` / `max_concat` are given."""
        it, concat = limits
        return cls(iterations=kw.pop("iterations", None) or it, max_concat=kw.pop("max_concat", None) or concat, **kw)


def edge_spec(spec: SearchSpec, settings: BuildSettings, horizon: int) -> SearchSpec:
    """An edge tree's spec: position guidance, the edge limits, rollouts no longer than an edge."""
    return replace(spec, kind="position", budget=settings.iterations * spec.children, max_concat=settings.max_concat,
                   full_horizon=settings.max_concat * horizon, tolerance=settings.epsilon)


#: A pair is skipped when another waypoint lies on its way: a route through it at most this much longer.
DETOUR = 1.1
PAIR_RULES = ("neighbours", "reach", "all")


def waypoint_pairs(knowledge: WorldKnowledge, waypoints, reach_steps: int, rule: str = "neighbours",
                   epsilon: float = GOAL_TOLERANCE) -> list[tuple[int, int]]:
    """Unordered pairs (i < j) to grow edge trees for (edges are reversible, so one order suffices).
    'all': every pair (the paper, up to order). 'reach': pairs whose known top-speed distance d(i, j)
    (to within ε) fits one edge (`reach_steps`). 'neighbours': of those, the pairs with no waypoint k on
    their way, d(i, k) + d(k, j) <= DETOUR * (d(i, j) + ε / speed): the graph still has a path i -> k -> j."""
    if rule not in PAIR_RULES:
        raise UserError(f"unknown pair rule {rule!r}; choose one of: {', '.join(PAIR_RULES)}")
    n = len(waypoints)
    if rule == "all":
        return [(i, j) for i in range(n) for j in range(i + 1, n)]
    d = knowledge.steps_between(waypoints, epsilon)
    d = np.where(d >= 0, d, np.iinfo(np.int32).max).astype(np.int64)
    pairs = []
    for i in range(n):
        for j in range(i + 1, n):
            if d[i, j] > reach_steps:
                continue
            others = [k for k in range(n) if k not in (i, j)]
            # distances run to within ε of their end, so a two-hop route saves ε once: add it back
            if rule == "neighbours" and any(d[i, k] + d[k, j] <= DETOUR * (d[i, j] + epsilon / knowledge.speed) for k in others):
                continue
            pairs.append((i, j))
    return pairs


def pair_edges(waypoints, i: int, plans, epsilon: float) -> list[Edge]:
    """The edges a pair tree's plans give: to every waypoint they pass within ε, both directions."""
    g = ConnectivityGraph(waypoints, epsilon, reversible=True)
    for plan in plans:
        g.add_plan(i, plan)
    return g.edge_list()


def open_graph(knowledge: WorldKnowledge, waypoints, spec: SearchSpec, horizon: int, settings: BuildSettings,
               path: Path, checkpoint: str, *, force: bool = False) -> PlanGraph:
    """The plan graph in `path`: resumed (a half-written tail dropped) or, new or with `force`, created
    with its pair list and no finished pair yet. The header records the knowledge it was built with."""
    waypoints = np.asarray(waypoints, dtype=np.float64)
    record = {**asdict(settings), "horizon": horizon, "samples": spec.samples, "guidance": list(spec.guidance),
              "knowledge": knowledge.mode, "knowledge_key": knowledge.key}
    path = Path(path)
    if path.exists() and not force:
        graph = graph_file.read(path, knowledge.world_name, checkpoint, allow_partial=True)
        if graph.settings != record or not np.allclose(graph.waypoints, waypoints):
            raise UserError(f"graph file {path} was built with other settings or waypoints; pass --force to "
                            f"rebuild it, or --out another file")
        graph_file.drop_partial_tail(path, graph)
        return graph
    pairs = waypoint_pairs(knowledge, waypoints, settings.max_concat * horizon, settings.pairs, settings.epsilon)
    graph = PlanGraph(knowledge.world_name, checkpoint, waypoints, record, pairs)
    graph_file.create(path, graph)
    return graph


def pending_pairs(graph: PlanGraph) -> list[tuple[int, int]]:
    """The pairs of `graph` still without a tree's result."""
    return [p for p in graph.pairs if p not in graph.done]


def grow_pairs(graph: PlanGraph, knowledge: WorldKnowledge, spec: SearchSpec, horizon: int, settings: BuildSettings,
               backend: Backend, path: Path, *,
               on_pair: Callable[[PlanGraph, tuple, list], None] | None = None) -> PlanGraph:
    """Grow a tree for every pending pair of `graph` on `backend`. Each finished pair is on disk before
    the next report is handled, so an interruption loses no finished edge."""
    waypoints = np.asarray(graph.waypoints, dtype=np.float64)
    todo = pending_pairs(graph)
    tree_spec = edge_spec(spec, settings, horizon)
    jobs = [TreeJob(f"pair:{knowledge.world_name}:{knowledge.mode}:{i}-{j}:{settings.seed}", knowledge,
                    tuple(map(float, waypoints[i])), replace(tree_spec, target=tuple(map(float, waypoints[j]))),
                    tree_seed(settings.seed, i, j)) for i, j in todo]
    for report in backend.run_jobs(jobs, settings.iterations):
        pair = todo[report.tree]
        edges = pair_edges(waypoints, pair[0], report.plans, settings.epsilon)
        graph_file.append_pair(path, pair, edges, {**asdict(report.stats or SearchStats()), "dead": report.dead})
        graph.done[pair] = edges
        if on_pair:
            on_pair(graph, pair, edges)
    return graph


def build_graph(knowledge: WorldKnowledge, waypoints, spec: SearchSpec, horizon: int, settings: BuildSettings,
                backend: Backend, path: Path, checkpoint: str, *, force: bool = False,
                on_start: Callable[[PlanGraph], None] | None = None,
                on_pair: Callable[[PlanGraph, tuple, list], None] | None = None) -> PlanGraph:
    """Build (or resume) the plan graph in `path`: `open_graph`, then `grow_pairs`."""
    graph = open_graph(knowledge, waypoints, spec, horizon, settings, path, checkpoint, force=force)
    if on_start:
        on_start(graph)
    return grow_pairs(graph, knowledge, spec, horizon, settings, backend, Path(path), on_pair=on_pair)


def nearest(steps_from: np.ndarray, k: int) -> list[int]:
    """The k waypoints with the fewest steps (reachable ones only)."""
    order = [int(i) for i in np.argsort(np.where(steps_from >= 0, steps_from, np.iinfo(np.int64).max))]
    return [i for i in order if steps_from[i] >= 0][:k]


class PreplanComposer(GraphComposer):
    """Queries over a built `PlanGraph`: start and goal linked to it by a few trees, then synthesis."""

    name = "preplan"

    def __init__(self, backend: Backend, graph: PlanGraph, spec: SearchSpec, horizon: int, knowledge: WorldKnowledge,
                 settings: SearchSettings = SearchSettings(iterations=20, per_call=1), *, neighbours: int = 4,
                 max_concat: int = 2, shortcut: bool = True, retry: bool = False):
        super().__init__(backend, spec, settings, knowledge, shortcut=shortcut, retry=retry)
        self.graph = graph
        self.base = graph.edges()
        self.horizon = horizon
        self.neighbours = neighbours
        self.max_concat = max_concat

    def job(self, episode: Episode, rng: np.random.Generator) -> GraphSearchJob:
        seed = int(rng.integers(2**63 - 1))
        k = self.knowledge
        w = self.graph.waypoints
        n = len(w)
        start, goal = np.asarray(episode.states[-1], float), np.asarray(episode.target, float)
        points = np.vstack([w, start, goal])
        eps = self.settings.epsilon
        spec = replace(self.spec, kind="position", budget=self.settings.iterations * self.spec.children,
                       max_concat=self.max_concat, full_horizon=self.max_concat * self.horizon, tolerance=eps)
        steps_start = k.steps_from(start, np.vstack([w, goal]), eps)      # waypoints, then the goal
        steps_goal = k.steps_from(goal, w, eps)
        search = f"pc:{k.world_name}:{k.mode}:{start[:2].tolist()}->{goal[:2].tolist()}:{seed}"
        trees, nodes = [], []

        def add(origin_node: int, target) -> None:
            index = len(trees)
            trees.append(TreeJob(search, k, tuple(map(float, points[origin_node])),
                                 replace(spec, target=tuple(map(float, target))), tree_seed(seed, index)))
            nodes.append(origin_node)

        if 0 <= steps_start[n] <= self.max_concat * self.horizon:
            add(n, goal)                                    # the goal is within one query tree's reach
        for a, b in zip(nearest(steps_start[:n], self.neighbours), nearest(steps_goal, self.neighbours)):
            add(n, w[a])
            add(b, goal)
        return GraphSearchJob(search, points, n, n + 1, trees, nodes, self.settings, base=self.base, knowledge=k)
