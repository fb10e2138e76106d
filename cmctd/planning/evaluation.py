"""Evaluation harness: items (queries or tasks) x seeds, executed in MuJoCo, summarised as the paper
reports them, for every family through one runner (`run_item`).

Per run: success (the env's own flag), executed steps, steps / the evaluator's reference (the physical
minimum on PointMaze worlds; successful runs), planning time (wall time of `solve` minus the time spent
stepping the env), the knowledge mode the planner ran with ('oracle' for the scripted oracle, which
reads the env map) and the family's checks of the executed plans (PointMaze: how many went through a
wall of the env map). The evaluator alone reads the env (the reference, the checks, the start and goal
it records).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Iterable

import numpy as np

from cmctd.planning.family import Setup
from cmctd.planning.planner import Planner
from cmctd.planning.run import Run, RunResult
from cmctd.search.knowledge import mode_label


@dataclass(frozen=True)
class Summary:
    """Aggregates over runs: success %, mean executed steps, mean steps / physical minimum (successes),
    median planning time."""

    world: str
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
        return cls(results[0].world, results[0].planner, len(results),
                   100.0 * float(np.mean([r.success for r in results])),
                   float(np.mean([r.steps for r in results])),
                   float(np.mean(ratios)) if ratios else None,
                   float(np.median(times)), float(np.mean(times)), results[0].knowledge)


def knowledge_mode(planner: Planner) -> str:
    """The knowledge mode a planner runs with, as results record it."""
    return "oracle" if planner.knowledge is None else planner.knowledge.mode


def knowledge_detail(planner: Planner) -> dict:
    """What results files record of the knowledge a planner runs with (its `describe()`; the scripted
    oracle, which knows none, reads the env map)."""
    if planner.knowledge is None:
        return {"mode": "oracle", "label": mode_label("oracle")}
    return planner.knowledge.describe()


def run_item(setup: Setup, item, planner: Planner, seed: int, *, max_steps: int | None = None,
             noisy: bool = False) -> Run:
    """Run `planner` on one item (a query or a task) of `setup`'s world with one seed; the planner's
    solution of a fresh episode (closed afterwards), timed."""
    family = setup.family
    episode = family.episode(setup, item, seed, max_steps=max_steps, noisy=noisy)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    try:
        solution = planner.solve(episode, rng)
    finally:
        episode.close()
    total = time.perf_counter() - t0
    start, goal = family.endpoints(episode)
    result = RunResult(setup.name, planner.name, family.label(item), seed, episode.success, episode.steps,
                       family.physical_min(setup, episode), total - episode.exec_time, episode.exec_time,
                       list(map(float, start)), list(map(float, goal)), solution.stats, knowledge_mode(planner),
                       family.plan_checks(setup, episode))
    return Run(result, episode, solution.trace)


def evaluate(setup: Setup, planner: Planner, items: Iterable, seeds: Iterable[int], *,
             max_steps: int | None = None, noisy: bool = False,
             on_run: Callable[[Run], None] | None = None) -> list[RunResult]:
    """Every item with every seed; `on_run` sees each run as it finishes (progress, pictures)."""
    results = []
    seeds = list(seeds)
    for item in items:
        for seed in seeds:
            run = run_item(setup, item, planner, seed, max_steps=max_steps, noisy=noisy)
            results.append(run.result)
            if on_run is not None:
                on_run(run)
    return results
