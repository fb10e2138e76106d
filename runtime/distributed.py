"""The Distributed Composer (paper §3.2, appendix D): trees from the start and the maze's waypoints,
each guided toward the task goal, connected when a plan passes another tree's origin; the search loop
is `cmctd.runtime.graph_search.run_search` on whichever back end the composer is given."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from cmctd.planning.episode import Episode
from cmctd.search.knowledge import WorldKnowledge
from cmctd.search.tree import SearchSpec
from cmctd.planning.planner import Planner, SearchTrace, Solution
from cmctd.runtime.backend import Backend
from cmctd.runtime.graph_search import GraphSearchJob, SearchSettings
from cmctd.runtime.tree_worker import TreeJob


def tree_seed(seed: int, *key: int) -> int:
    """A tree's own seed, from the query's seed and the tree's key (its origin, or its pair)."""
    return int(np.random.SeedSequence([seed, *key]).generate_state(1)[0])


def distributed_job(search: str, knowledge: WorldKnowledge, origins, goal, spec: SearchSpec, seed: int,
                    settings: SearchSettings = SearchSettings()) -> GraphSearchJob:
    """origins [N, D], row 0 the start; graph nodes: the origins, then the goal state (node N). D is
    the world's state size (PointMaze: 2; a visual world: estimated position, then the latent)."""
    goal = np.asarray(goal, dtype=np.float64).reshape(-1)
    origins = np.asarray(origins, dtype=np.float64).reshape(-1, len(goal))
    spec = replace(spec, target=tuple(map(float, goal)), kind="goal")
    trees = [TreeJob(search, knowledge, tuple(map(float, o)), spec, tree_seed(seed, i))
             for i, o in enumerate(origins)]
    points = np.concatenate([origins, goal.reshape(1, -1)])
    return GraphSearchJob(search, points, 0, len(origins), trees, list(range(len(origins))), settings,
                          knowledge=knowledge)


class GraphComposer(Planner):
    """What the graph composers share as planners: run a job on the back end, draw the graph, execute
    the (shortcut) stitched plan. Subclasses build the job. What they know of the world is `knowledge`."""

    name = "graph"

    def __init__(self, backend: Backend, spec: SearchSpec, settings: SearchSettings, knowledge: WorldKnowledge, *,
                 shortcut: bool = True, retry: bool = False):
        self.backend = backend
        self.retry = retry
        self.knowledge = knowledge
        self.spec = spec
        self.settings = settings
        self.shortcut = shortcut

    def job(self, episode: Episode, rng: np.random.Generator) -> GraphSearchJob:
        raise NotImplementedError

    def solve(self, episode: Episode, rng: np.random.Generator) -> Solution:
        """Search, execute the stitched plan; with `retry` (the visual and ant worlds, whose learned
        controllers drift from a plan) search again from where a run that ended short stopped, within the
        steps left."""
        totals = {"expansions": 0, "samples": 0, "sampler_calls": 0, "search_seconds": 0.0, "plan_steps": 0}
        explored: list[np.ndarray] = []
        searches = 0
        while True:
            job = self.job(episode, rng)
            if not self.shortcut:           # executed as planned: the length limit counts the plan's steps
                job = replace(job, knowledge=None)
            if self.retry:                  # the stitched plan must fit the steps the episode has left
                job = replace(job, settings=replace(job.settings, full_horizon=min(job.settings.full_horizon,
                                                                                   episode.steps_left)))
            result = self.backend.search(job)
            plan = result.plan
            if self.shortcut and len(plan) > 1:
                plan = self.knowledge.shortcut(plan)
            followed = episode.follow(plan)
            searches += 1
            explored += result.explored
            for key, value in (("expansions", result.expansions), ("samples", result.samples),
                               ("sampler_calls", result.sampler_calls), ("search_seconds", result.seconds),
                               ("plan_steps", result.plan_steps)):
                totals[key] += value
            if not self.retry or episode.done or followed.stuck or len(plan) < 2:
                break                # (a search with nothing to execute, "no path" at the start, ends it)
        points = job.points[:, :2]
        trace = SearchTrace(tuple(explored), points, tuple((points[e.a], points[e.b]) for e in result.edges))
        stats = {"search_success": result.success, "reason": result.reason, "trees": result.trees,
                 "dead_trees": result.dead_trees, "edges": len(result.edges), "rounds": result.rounds,
                 "path": result.path, "expected_steps": result.executed_steps,
                 "first_fit_steps": result.first_fit_steps, "finish_round": self.settings.finish_round, **totals,
                 "search_seconds": round(totals["search_seconds"], 3)}
        if self.retry:
            stats["searches"] = searches
        return Solution(stats, trace)

    def runtime_summary(self) -> dict:
        """Where the search ran, and the model servers' batching statistics."""
        return {"runtime": self.backend.description, "model_servers": self.backend.stats()}

    def prepare(self) -> None:
        """Start the back end (Ray actors) before the first query is timed."""
        self.backend.prepare()

    def close(self) -> None:
        self.backend.close()


class DistributedComposer(GraphComposer):
    """Origins = the agent's state + `waypoints` (states [K, D]); trees use `spec` (target = the goal
    state). The episode is read through what every world's episode offers a planner: `states` (the
    last is where the agent is) and `target`."""

    name = "distributed"

    def __init__(self, backend: Backend, waypoints, spec: SearchSpec, knowledge: WorldKnowledge,
                 settings: SearchSettings = SearchSettings(), *, shortcut: bool = True, retry: bool = False):
        super().__init__(backend, spec, settings, knowledge, shortcut=shortcut, retry=retry)
        waypoints = np.asarray(waypoints, dtype=np.float64)
        self.waypoints = waypoints.reshape(len(waypoints), -1)

    def job(self, episode: Episode, rng: np.random.Generator) -> GraphSearchJob:
        seed = int(rng.integers(2**63 - 1))
        k = self.knowledge
        spec = replace(self.spec, budget=self.settings.iterations * self.spec.children)
        start = np.asarray(episode.states[-1], dtype=np.float64).reshape(1, -1)
        goal = np.asarray(episode.target, dtype=np.float64)
        origins = np.concatenate([start, self.waypoints])
        return distributed_job(f"dc:{k.world_name}:{k.mode}:{start[0, :2].tolist()}->{goal[:2].tolist()}:{seed}",
                               k, origins, goal, spec, seed, self.settings)
