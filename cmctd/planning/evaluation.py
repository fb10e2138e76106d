"""Evaluation harness: queries x seeds, executed in MuJoCo, summarised as the paper reports them.

Per run: success (the env's own flag), executed steps, steps / physical minimum (successful runs),
and planning time (wall time of `solve` minus the time spent stepping the env), and the knowledge mode
the planner ran with (`cmctd.pointmaze.knowledge`; 'oracle' for the scripted oracle, which reads the env map).
The evaluator alone reads the env's map (the physical minimum).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Callable, Iterable

import numpy as np

from cmctd.planning.episode import MAX_EPISODE_STEPS, Episode
from cmctd.planning.planner import Planner, SearchTrace
from cmctd.pointmaze.world import Query, World


@dataclass
class RunResult:
    """One executed query."""

    maze: str
    planner: str
    query: str
    seed: int
    success: bool
    steps: int
    physical_min: int
    planning_time: float
    exec_time: float
    start_xy: list[float]
    goal_xy: list[float]
    stats: dict = field(default_factory=dict)
    knowledge: str = "data"

    @property
    def steps_ratio(self) -> float | None:
        return self.steps / self.physical_min if self.success and self.physical_min > 0 else None

    def to_json(self) -> dict:
        d = asdict(self)
        d["steps_ratio"] = self.steps_ratio
        return d


@dataclass(frozen=True)
class Summary:
    """Aggregates over runs: success %, mean executed steps, mean steps / physical minimum (successes),
    median planning time."""

    maze: str
    planner: str
    runs: int
    success_pct: float
    mean_steps: float
    mean_steps_ratio: float | None
    median_planning_time: float
    mean_planning_time: float
    knowledge: str = "data"

    @classmethod
    def of(cls, results: list[RunResult]) -> "Summary":
        ratios = [r.steps_ratio for r in results if r.steps_ratio is not None]
        times = [r.planning_time for r in results]
        return cls(results[0].maze, results[0].planner, len(results),
                   100.0 * float(np.mean([r.success for r in results])),
                   float(np.mean([r.steps for r in results])),
                   float(np.mean(ratios)) if ratios else None,
                   float(np.median(times)), float(np.mean(times)), results[0].knowledge)


@dataclass(frozen=True)
class Run:
    """One executed query: its result, the finished episode (executed plans and path) and the trace of
    the planner's search."""

    result: RunResult
    episode: Episode
    trace: SearchTrace


def _solve(planner: Planner, episode, seed: int):
    """The planner's solution of a fresh episode (closed afterwards) and the wall time it took."""
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    try:
        solution = planner.solve(episode, rng)
    finally:
        episode.close()
    return solution, time.perf_counter() - t0


def run_query(world: World, query: Query, planner: Planner, seed: int, *,
              max_steps: int = MAX_EPISODE_STEPS, noisy: bool = False) -> Run:
    """Run `planner` on one query with one seed."""
    episode = Episode(world, query, max_steps=max_steps, noisy=noisy, seed=seed)
    solution, total = _solve(planner, episode, seed)
    physical = world.geometry.physical_min_steps(episode.start_xy, episode.goal_xy, world.goal_tolerance)
    result = RunResult(world.name, planner.name, query.label, seed, episode.success, episode.steps,
                       physical, total - episode.exec_time, episode.exec_time,
                       episode.start_xy.tolist(), episode.goal_xy.tolist(), solution.stats, knowledge_mode(planner))
    return Run(result, episode, solution.trace)


def knowledge_mode(planner: Planner) -> str:
    """The knowledge mode a planner runs with, as results record it."""
    return "oracle" if planner.knowledge is None else planner.knowledge.mode


def evaluate_all(items: Iterable, seeds: Iterable[int], run_one: Callable[[object, int], Run],
                 on_run: Callable[[Run], None] | None = None) -> list[RunResult]:
    """`run_one(item, seed)` for every item (query, task) with every seed; `on_run` sees each run as it
    finishes (progress, pictures)."""
    results = []
    seeds = list(seeds)
    for item in items:
        for seed in seeds:
            run = run_one(item, seed)
            results.append(run.result)
            if on_run is not None:
                on_run(run)
    return results


def evaluate(world: World, planner: Planner, queries: Iterable[Query], seeds: Iterable[int], *,
             max_steps: int = MAX_EPISODE_STEPS, noisy: bool = False,
             on_run: Callable[[Run], None] | None = None) -> list[RunResult]:
    """Every query with every seed; `on_run` sees each result as it finishes (progress, pictures)."""
    return evaluate_all(queries, seeds, lambda q, seed: run_query(world, q, planner, seed, max_steps=max_steps,
                                                                  noisy=noisy), on_run)


def evaluate_cube(world, planner: Planner, controller, tasks: Iterable[int], seeds: Iterable[int], *,
                  max_steps: int | None = None, on_run: Callable[[Run], None] | None = None) -> list[RunResult]:
    """Every cube task with every seed (`run_cube_task`); `on_run` sees each run as it finishes."""
    return evaluate_all(tasks, seeds, lambda t, seed: run_cube_task(world, t, planner, controller, seed,
                                                                    max_steps=max_steps), on_run)


def run_cube_task(world, task_id: int, planner: Planner, controller, seed: int, *,
                  max_steps: int | None = None) -> Run:
    """Run `planner` on OGBench's cube task `task_id` with one seed, plans tracked by `controller`
    (`cmctd.cube.episode`). The record is `RunResult`'s (no physical minimum: 0)."""
    from cmctd.cube.episode import CubeEpisode

    episode = CubeEpisode(world, task_id, controller, max_steps=max_steps, seed=seed)
    solution, total = _solve(planner, episode, seed)
    result = RunResult(world.name, planner.name, f"task{task_id}", seed, episode.success, episode.steps, 0,
                       total - episode.exec_time, episode.exec_time, episode.start_state.tolist(),
                       episode.target.tolist(), solution.stats, knowledge_mode(planner))
    return Run(result, episode, solution.trace)


def run_visual_query(world, query: Query, planner: Planner, vision, seed: int, *,
                     max_steps: int = MAX_EPISODE_STEPS, full_speed: bool = True) -> Run:
    """Run `planner` on one Visual PointMaze query with one seed (`cmctd.visual.episode`); the
    evaluator's physical minimum and start / goal positions are the simulator's."""
    from cmctd.visual.episode import VisualEpisode

    episode = VisualEpisode(world, query, vision, max_steps=max_steps, seed=seed, full_speed=full_speed)
    solution, total = _solve(planner, episode, seed)
    maze = world.world
    physical = maze.geometry.physical_min_steps(episode.start_xy, episode.goal_xy, maze.goal_tolerance)
    result = RunResult(world.name, planner.name, query.label, seed, episode.success, episode.steps, physical,
                       total - episode.exec_time, episode.exec_time, episode.start_xy.tolist(),
                       episode.goal_xy.tolist(), solution.stats, knowledge_mode(planner))
    return Run(result, episode, solution.trace)
