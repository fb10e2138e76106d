"""The plan graph of the graph composers (paper §3.2 eqs. 7-8, §3.3) and shortest-path synthesis.

Nodes are points: the Distributed Composer's tree origins plus the goal, or the Preplan Composer's
waypoints plus a query's start and goal. When a plan grown from node i passes within ε of node j, the
edge i -> j is added with the plan cut at its first frame within ε of node j; its cost is that prefix's
number of env steps (a shorter plan replaces a longer one). Synthesis is Dijkstra over the costs
(networkx); the stitched plan is the edges' plans end to end, and it *fits* when its length is within
the full-plan horizon L.

`reversible` (our addition, on by default): PointMaze's dynamics are symmetric (a plan run backwards
is as feasible as forwards, the speed limit is per axis), so the same crossing also adds the edge
j -> i with the prefix reversed (except out of a `sinks` node such as the goal). It doubles what each
plan connects: a tree heading for the goal that passes the start links the start to that tree's origin.

ε is the stitching threshold between nodes; a `sinks` node (the goal) is reached within the task's
arrival radius (`sink_radius`, the trees' own) whatever ε. The paper's algorithm uses ε for both; with
ε > 1 a stitched plan would then end up to ε short of the goal, where the agent stops (PointMaze medium,
Distributed, 0 / 15 at ε = 2 and at 5), and with ε < 1 a tree that arrived would not connect.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from cmctd.search.knowledge import GOAL_TOLERANCE


@dataclass(frozen=True)
class Edge:
    """A plan from node `a` to node `b` of `cost` env steps; `plan` [cost + 1, D] where it is carried
    (None in a search's report, which names the connection only). Equal when a, b and cost are."""

    a: int
    b: int
    cost: int
    plan: np.ndarray | None = field(default=None, compare=False, repr=False)

    def without_plan(self) -> "Edge":
        return Edge(self.a, self.b, self.cost)


@dataclass(frozen=True)
class Synthesis:
    """A shortest stitched plan: the node path, the plan's frames and its length in env steps."""

    path: list[int]
    plan: np.ndarray
    steps: int


class ConnectivityGraph:
    """A directed graph over node states [N, D] whose edges carry plans [T, D] and step costs. Nodes
    and plans are compared on their positions (`points`, the first two numbers: PointMaze's whole state,
    a visual world's estimated position before its latent)."""

    def __init__(self, states, epsilon: float = GOAL_TOLERANCE, reversible: bool = True, sinks=(),
                 sink_radius: float = GOAL_TOLERANCE):
        states = np.asarray(states, dtype=np.float64)
        self.states = states.reshape(len(states), -1) if states.ndim > 1 else states.reshape(-1, 2)
        self.points = self.states[:, :2]
        self.reversible = reversible
        self.sinks = set(sinks)
        self.radius = np.full(len(self.points), float(epsilon))      # how near a plan must pass each node
        self.radius[list(self.sinks)] = sink_radius
        self.graph = nx.DiGraph()
        self.graph.add_nodes_from(range(len(self.points)))

    def add_plan(self, node: int, plan: np.ndarray, only=None) -> list[int]:
        """Connect a plan grown from `node` (its first frame there) to every node it passes within ε of
        (a sink: within `sink_radius`), or only to the nodes in `only`; returns the nodes whose edge is
        new or got shorter."""
        plan = np.asarray(plan, dtype=np.float64)
        candidates = np.arange(len(self.points)) if only is None else np.asarray(list(only), dtype=np.int64)
        dist = np.linalg.norm(plan[:, None, :2] - self.points[candidates][None], axis=-1)     # [T, C]
        near = dist < self.radius[candidates][None]
        changed = []
        for c in np.flatnonzero(near.any(axis=0)):
            j = int(candidates[c])
            if j == node:
                continue
            cut = int(near[:, c].argmax())
            if self.offer(node, j, plan[: cut + 1]):
                changed.append(j)
            if self.reversible and j not in self.sinks and self.offer(j, node, plan[cut::-1]):
                changed.append(j)
        return changed

    def offer(self, a: int, b: int, plan: np.ndarray, cost: int | None = None) -> bool:
        """Keep `plan` as edge a -> b if there is none yet or it is cheaper."""
        cost = len(plan) - 1 if cost is None else cost
        if self.graph.has_edge(a, b) and self.graph.edges[a, b]["cost"] <= cost:
            return False
        self.graph.add_edge(a, b, cost=cost, plan=np.asarray(plan))
        return True

    @property
    def edges(self) -> int:
        return self.graph.number_of_edges()

    def edge_list(self) -> list[Edge]:
        """Every edge, with its plan."""
        return [Edge(a, b, d["cost"], d["plan"]) for a, b, d in self.graph.edges(data=True)]

    def synthesize(self, source: int, target: int) -> Synthesis | None:
        """The cheapest source -> target plan, or None while the target is unreachable."""
        try:
            path = nx.dijkstra_path(self.graph, source, target, weight="cost")
        except nx.NetworkXNoPath:
            return None
        return self._stitch(path)

    def closest_reachable(self, source: int, target: int) -> Synthesis:
        """The cheapest plan to the reachable node nearest the target (a failed search's best effort)."""
        lengths = nx.single_source_dijkstra_path_length(self.graph, source, weight="cost")
        goal = self.points[target]
        best = min(lengths, key=lambda n: (float(np.linalg.norm(self.points[n] - goal)), lengths[n]))
        return self._stitch(nx.dijkstra_path(self.graph, source, best, weight="cost"))

    def _stitch(self, path: list[int]) -> Synthesis:
        """Edge plans end to end (each starts at or within ε of its node, so the stitched plan hops
        less than ε onto each node on the path)."""
        if len(path) == 1:
            return Synthesis(path, self.states[path[0]][None], 0)
        edges = [self.graph.edges[a, b] for a, b in zip(path[:-1], path[1:])]
        return Synthesis(path, np.concatenate([e["plan"] for e in edges]), sum(e["cost"] for e in edges))
