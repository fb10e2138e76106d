"""The Distributed Composer (paper §3.2, appendix D), written once for every back end.

Trees grow from many origins (the start plus the maze's waypoints), each guided toward the task goal.
After every tree report the coordinator logic adds the report's plans to the connectivity graph
(`cmctd.connectivity`), and when an edge changed it runs shortest-path synthesis; as soon as the
stitched plan fits the full-plan horizon L it stops every tree, in-flight work included. Reports arrive
in canonical order (`runtime.backend`), so the in-process and the Ray back end find the same plan.
`run_search` is what the coordinator actor runs; `DistributedComposer` is the planner on top.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Callable, Protocol

import numpy as np

from cmctd.connectivity import ConnectivityGraph
from cmctd.execution import Episode
from cmctd.maze import GOAL_TOLERANCE
from cmctd.paths import shortcut
from cmctd.tree import SearchSpec
from runtime.backend import Backend
from runtime.tree_worker import TreeJob

#: Plans kept per search for pictures (each decimated to every `EXPLORED_STRIDE`-th frame).
EXPLORED_MAX = 3000
EXPLORED_STRIDE = 4


@dataclass(frozen=True)
class DistributedSettings:
    """iterations: the per-tree search cap (paper: 100); per_call: iterations per tree per round (K);
    epsilon: the connection distance; full_horizon: the length limit L of the stitched plan; reversible:
    a plan also connects backwards (`cmctd.connectivity`; False is the paper's rule)."""

    iterations: int = 100
    per_call: int = 2
    epsilon: float = GOAL_TOLERANCE
    full_horizon: int = 1000
    reversible: bool = True

    @property
    def rounds(self) -> int:
        return -(-self.iterations // self.per_call)


@dataclass(frozen=True)
class SearchJob:
    """One Distributed Composer query. origins [N, 2], row 0 the start; spec: the trees' search spec
    (its target is the goal)."""

    search: str
    maze: str
    grid: np.ndarray
    origins: np.ndarray
    goal: tuple[float, float]
    spec: SearchSpec
    seed: int
    settings: DistributedSettings = DistributedSettings()

    def tree_jobs(self) -> list[TreeJob]:
        return [TreeJob(self.search, self.maze, self.grid, tuple(map(float, o)), self.spec,
                        int(np.random.SeedSequence([self.seed, i]).generate_state(1)[0]))
                for i, o in enumerate(self.origins)]


@dataclass
class DistributedResult:
    """success: the stitched plan reaches the goal within L. reason: 'fits', 'too long' (a path, over
    L), 'no path' or 'stopped'. plan: the stitched plan (on failure the best effort: the path to the
    reachable node nearest the goal); path: graph nodes (0 the start, trees + 1 = the goal)."""

    success: bool
    reason: str
    plan: np.ndarray
    path: list[int]
    plan_steps: int
    edges: list[tuple[int, int, int]]
    rounds: int
    trees: int
    dead_trees: int
    expansions: int
    samples: int
    sampler_calls: int
    seconds: float
    explored: list[np.ndarray] = field(default_factory=list)


def run_search(job: SearchJob, backend: Backend, run_id: int,
               should_stop: Callable[[], bool] = lambda: False) -> DistributedResult:
    """Grow the job's trees on `backend` until a stitched plan fits L, the trees are spent, or a stop."""
    t0 = time.perf_counter()
    s = job.settings
    graph = ConnectivityGraph(job.origins, job.goal, s.epsilon, s.reversible)
    jobs = job.tree_jobs()
    stats = {i: {} for i in range(len(jobs))}
    explored: list[np.ndarray] = []
    dead: set[int] = set()
    rounds = 0
    found = None
    reason = "no path"
    for report in backend.reports(jobs, s.rounds, s.per_call, run_id):
        rounds = max(rounds, report.round + 1)
        if report.dead:
            dead.add(report.tree)
        stats[report.tree] = report.stats or stats[report.tree]
        changed = False
        for plan in report.plans:
            changed |= bool(graph.add_plan(report.tree, plan))
            if len(explored) < EXPLORED_MAX:
                explored.append(plan[-101::EXPLORED_STRIDE].astype(np.float32))
        if changed:
            found = graph.synthesize()
            if found is not None and found.steps <= s.full_horizon:
                reason = "fits"
                break
            if found is not None:
                reason = "too long"
        if should_stop():
            reason = "stopped"
            break
    backend.stop(run_id)
    success = reason == "fits"
    best = found if found is not None else graph.closest_reachable()
    total = lambda key: int(sum(st.get(key, 0) for st in stats.values()))  # noqa: E731
    return DistributedResult(success, reason, best.plan, best.path, best.steps,
                             [(a, b, d["cost"]) for a, b, d in graph.graph.edges(data=True)], rounds, len(jobs),
                             len(dead), total("expansions"), total("samples"), total("sampler_calls"),
                             time.perf_counter() - t0, explored)


class Runtime(Protocol):
    """Where a Distributed Composer search runs: `InProcessRuntime` or the Ray coordinator."""

    def search(self, job: SearchJob) -> DistributedResult: ...


class InProcessRuntime:
    """The whole search in this process: the baseline, the unit-test back end, the determinism reference."""

    def __init__(self, sampler):
        from runtime.backend import InProcessBackend

        self.backend = InProcessBackend(sampler)
        self.run_id = 0

    def search(self, job: SearchJob) -> DistributedResult:
        self.run_id += 1
        return run_search(job, self.backend, self.run_id)


class DistributedComposer:
    """Planner: origins = the episode's start + `waypoints`; trees use `spec` (target = the goal)."""

    name = "distributed"

    def __init__(self, runtime: Runtime, waypoints: np.ndarray, spec: SearchSpec,
                 settings: DistributedSettings = DistributedSettings(), *, shortcut: bool = True):
        self.runtime = runtime
        self.waypoints = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
        self.spec = spec
        self.settings = settings
        self.shortcut = shortcut
        self.last: DistributedResult | None = None

    def job(self, episode: Episode, rng: np.random.Generator) -> SearchJob:
        goal = tuple(map(float, episode.goal_xy))
        spec = replace(self.spec, target=goal, budget=self.settings.iterations * self.spec.children)
        origins = np.concatenate([np.asarray(episode.start_xy, dtype=np.float64).reshape(1, 2), self.waypoints])
        g = episode.world.geometry
        seed = int(rng.integers(2**63 - 1))
        return SearchJob(f"{g.name}:{episode.start_xy.tolist()}->{list(goal)}:{seed}", g.name, g.grid, origins,
                         goal, spec, seed, self.settings)

    def solve(self, episode: Episode, rng: np.random.Generator) -> dict:
        job = self.job(episode, rng)
        result = self.runtime.search(job)
        self.last = result
        episode.search_plans = result.explored
        points = np.concatenate([job.origins, np.asarray(job.goal).reshape(1, 2)])
        episode.origins = job.origins
        episode.graph_edges = [(points[a], points[b]) for a, b, _ in result.edges]
        plan = result.plan
        if self.shortcut and len(plan) > 1:
            plan = shortcut(episode.world.geometry, plan)
        episode.follow(plan)
        return {"search_success": result.success, "reason": result.reason, "trees": result.trees,
                "dead_trees": result.dead_trees, "edges": len(result.edges), "rounds": result.rounds,
                "path": result.path, "plan_steps": result.plan_steps, "expansions": result.expansions,
                "samples": result.samples, "sampler_calls": result.sampler_calls,
                "search_seconds": round(result.seconds, 3)}

    def runtime_summary(self) -> dict:
        """Where the search ran, and the model servers' batching statistics where it has servers."""
        out = {"runtime": getattr(self.runtime, "description", "in-process")}
        stats = getattr(self.runtime, "server_stats", None)
        if stats:
            out["model_servers"] = stats()
        return out

    def prepare(self) -> None:
        """Start the runtime's workers (Ray actors) before the first query is timed."""
        prepare = getattr(self.runtime, "prepare", None)
        if prepare:
            prepare()

    def close(self) -> None:
        close = getattr(self.runtime, "close", None)
        if close:
            close()
