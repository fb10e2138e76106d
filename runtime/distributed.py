"""The Distributed Composer (paper §3.2, appendix D): trees from the start and the maze's waypoints,
each guided toward the task goal, connected when a plan passes another tree's origin; the search loop
is `cmctd.runtime.graph_search.run_search` on whichever back end the composer is given."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from cmctd.execution import Episode
from cmctd.knowledge import Knowledge
from cmctd.tree import SearchSpec
from cmctd.planner import Planner, SearchTrace, Solution
from cmctd.runtime.backend import Backend
from cmctd.runtime.graph_search import GraphSearchJob, SearchSettings
from cmctd.runtime.tree_worker import TreeJob


def tree_seed(seed: int, *key: int) -> int:
    """A tree's own seed, from the query's seed and the tree's key (its origin, or its pair)."""
    return int(np.random.SeedSequence([seed, *key]).generate_state(1)[0])


def distributed_job(search: str, knowledge: Knowledge, origins, goal, spec: SearchSpec, seed: int,
                    settings: SearchSettings = SearchSettings()) -> GraphSearchJob:
    """origins [N, 2], row 0 the start; graph nodes: the origins, then the goal (node N)."""
    origins = np.asarray(origins, dtype=np.float64).reshape(-1, 2)
    goal = tuple(map(float, goal))
    spec = replace(spec, target=goal, kind="goal")
    trees = [TreeJob(search, knowledge, tuple(map(float, o)), spec, tree_seed(seed, i))
             for i, o in enumerate(origins)]
    points = np.concatenate([origins, np.asarray(goal).reshape(1, 2)])
    return GraphSearchJob(search, points, 0, len(origins), trees, list(range(len(origins))), settings)


class GraphComposer(Planner):
    """What the graph composers share as planners: run a job on the back end, draw the graph, execute
    the (shortcut) stitched plan. Subclasses build the job. What they know of the world is `knowledge`."""

    name = "graph"

    def __init__(self, backend: Backend, spec: SearchSpec, settings: SearchSettings, knowledge: Knowledge, *,
                 shortcut: bool = True):
        self.backend = backend
        self.knowledge = knowledge
        self.spec = spec
        self.settings = settings
        self.shortcut = shortcut

    def job(self, episode: Episode, rng: np.random.Generator) -> GraphSearchJob:
        raise NotImplementedError

    def solve(self, episode: Episode, rng: np.random.Generator) -> Solution:
        job = self.job(episode, rng)
        result = self.backend.search(job)
        plan = result.plan
        if self.shortcut and len(plan) > 1:
            plan = self.knowledge.shortcut(plan)
        episode.follow(plan)
        trace = SearchTrace(tuple(result.explored), job.points,
                            tuple((job.points[e.a], job.points[e.b]) for e in result.edges))
        return Solution({"search_success": result.success, "reason": result.reason, "trees": result.trees,
                "dead_trees": result.dead_trees, "edges": len(result.edges), "rounds": result.rounds,
                "path": result.path, "plan_steps": result.plan_steps, "expansions": result.expansions,
                "samples": result.samples, "sampler_calls": result.sampler_calls,
                "search_seconds": round(result.seconds, 3)}, trace)

    def runtime_summary(self) -> dict:
        """Where the search ran, and the model servers' batching statistics."""
        return {"runtime": self.backend.description, "model_servers": self.backend.stats()}

    def prepare(self) -> None:
        """Start the back end (Ray actors) before the first query is timed."""
        self.backend.prepare()

    def close(self) -> None:
        self.backend.close()


class DistributedComposer(GraphComposer):
    """Origins = the episode's start + `waypoints`; trees use `spec` (target = the goal)."""

    name = "distributed"

    def __init__(self, backend: Backend, waypoints, spec: SearchSpec, knowledge: Knowledge,
                 settings: SearchSettings = SearchSettings(), *, shortcut: bool = True):
        super().__init__(backend, spec, settings, knowledge, shortcut=shortcut)
        self.waypoints = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)

    def job(self, episode: Episode, rng: np.random.Generator) -> GraphSearchJob:
        seed = int(rng.integers(2**63 - 1))
        k = self.knowledge
        spec = replace(self.spec, budget=self.settings.iterations * self.spec.children)
        origins = np.concatenate([np.asarray(episode.start_xy, dtype=np.float64).reshape(1, 2), self.waypoints])
        return distributed_job(f"dc:{k.maze}:{k.mode}:{episode.start_xy.tolist()}->{episode.goal_xy.tolist()}:{seed}",
                               k, origins, episode.goal_xy, spec, seed, self.settings)
