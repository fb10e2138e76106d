"""The Distributed Composer's connectivity graph (paper §3.2, eqs. 7-8) and shortest-path synthesis.

Nodes are the tree origins (node 0 the start) plus the goal. When a plan of tree i passes within ε of
node j, the edge i -> j is added with the plan cut at its first frame within ε of node j; its cost is
that prefix's number of env steps (a shorter plan replaces a longer one). Synthesis is Dijkstra over the
costs (networkx); the stitched plan is the edges' plans end to end, and it *fits* when its length is
within the full-plan horizon L.

`reversible` (our addition, on by default): PointMaze's dynamics are symmetric (a plan run backwards
is as feasible as forwards, the speed limit is per axis), so the same crossing also adds the edge
j -> i with the prefix reversed. It doubles what each plan connects: a tree heading for the goal that
passes the start now links the start to that tree's origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np

from cmctd.maze import GOAL_TOLERANCE


@dataclass(frozen=True)
class Synthesis:
    """A shortest stitched plan: the node path, the plan's frames and its length in env steps."""

    path: list[int]
    plan: np.ndarray
    steps: int


class ConnectivityGraph:
    """Origins [N, 2] (row 0 the start) and a goal; `goal_index` = N."""

    def __init__(self, origins, goal, epsilon: float = GOAL_TOLERANCE, reversible: bool = True):
        self.origins = np.asarray(origins, dtype=np.float64).reshape(-1, 2)
        self.points = np.concatenate([self.origins, np.asarray(goal, dtype=np.float64).reshape(1, 2)])
        self.goal_index = len(self.origins)
        self.epsilon = epsilon
        self.reversible = reversible
        self.graph = nx.DiGraph()
        self.graph.add_nodes_from(range(len(self.points)))
        self.plans_seen = 0

    def add_plan(self, tree: int, plan: np.ndarray) -> list[int]:
        """Connect tree `tree`'s plan (its first frame is that tree's origin) to every node it passes
        within ε of; returns the nodes whose edge from `tree` is new or got shorter."""
        plan = np.asarray(plan, dtype=np.float64)
        self.plans_seen += 1
        dist = np.linalg.norm(plan[:, None] - self.points[None], axis=-1)       # [T, N + 1]
        near = dist < self.epsilon
        changed = []
        for j in map(int, np.flatnonzero(near.any(axis=0))):
            if j == tree:
                continue
            cut = int(near[:, j].argmax())
            if self._offer(tree, j, plan[: cut + 1]):
                changed.append(j)
            if self.reversible and j != self.goal_index and self._offer(j, tree, plan[cut::-1]):
                changed.append(j)
        return changed

    def _offer(self, a: int, b: int, plan: np.ndarray) -> bool:
        """Keep `plan` as edge a -> b if there is none yet or it is shorter."""
        cost = len(plan) - 1
        if self.graph.has_edge(a, b) and self.graph.edges[a, b]["cost"] <= cost:
            return False
        self.graph.add_edge(a, b, cost=cost, plan=plan)
        return True

    @property
    def edges(self) -> int:
        return self.graph.number_of_edges()

    def synthesize(self) -> Synthesis | None:
        """The cheapest start -> goal plan, or None while the goal is unreachable in the graph."""
        try:
            path = nx.dijkstra_path(self.graph, 0, self.goal_index, weight="cost")
        except nx.NetworkXNoPath:
            return None
        return self._stitch(path)

    def closest_reachable(self) -> Synthesis:
        """The cheapest plan to the reachable node nearest the goal (a failed search's best effort)."""
        lengths = nx.single_source_dijkstra_path_length(self.graph, 0, weight="cost")
        goal = self.points[self.goal_index]
        best = min(lengths, key=lambda n: (float(np.linalg.norm(self.points[n] - goal)), lengths[n]))
        return self._stitch(nx.dijkstra_path(self.graph, 0, best, weight="cost"))

    def _stitch(self, path: list[int]) -> Synthesis:
        """Edge plans end to end (each starts exactly at its origin, so the stitched plan passes through
        every origin on the path; the hop onto it is under ε)."""
        if len(path) == 1:
            return Synthesis(path, self.points[path[0]][None], 0)
        edges = [self.graph.edges[a, b] for a, b in zip(path[:-1], path[1:])]
        return Synthesis(path, np.concatenate([e["plan"] for e in edges]), sum(e["cost"] for e in edges))
