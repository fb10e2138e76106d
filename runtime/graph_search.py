"""The graph composers' search loop (paper §3.2 and §3.3), written once for every back end.

Trees grow from nodes of a plan graph (`cmctd.search.connectivity`). After every tree report the loop adds the
report's plans to the graph, and when an edge changed it runs shortest-path synthesis from the source
to the target node; as soon as the stitched plan fits the full-plan horizon L it stops every tree,
in-flight work included (by default after the rest of that round's reports, keeping the shortest
stitched plan that fits: `SearchSettings.finish_round`). Reports arrive in canonical order (`cmctd.runtime.trees.canonical_reports`), so the
in-process and the Ray back end find the same plan. The Distributed Composer starts from an empty graph with one tree
per origin; a Preplan query starts from the prebuilt graph with a few trees linking the start and the
goal to it. `run_search` is what `cmctd.runtime.backend.LocalBackend` and the coordinator actor run.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from cmctd.search.connectivity import ConnectivityGraph, Edge, Synthesis
from cmctd.search.knowledge import GOAL_TOLERANCE, WorldKnowledge
from cmctd.runtime.tree_worker import SearchStats, TreeJob
from cmctd.runtime.trees import Trees, canonical_reports

#: Plans kept per search for pictures (each decimated to every `EXPLORED_STRIDE`-th frame).
EXPLORED_MAX = 3000
EXPLORED_STRIDE = 4


@dataclass(frozen=True)
class SearchSettings:
    """iterations: the per-tree search cap (paper: 100 for the Distributed Composer); per_call:
    iterations per tree per round (K); epsilon: the connection distance; full_horizon: the length limit
    L of the stitched plan; reversible: a plan also connects backwards (`cmctd.search.connectivity`; False is
    the paper's rule); finish_round: once a stitched plan fits, the rest of that round's reports are still
    read and the shortest fitting plan (in the steps the agent will take) is kept (False: the paper's stop
    at the first plan that fits; measured on pointmaze-giant random pairs, the first fit's route was up
    to 2.5 times the one the same round's later reports gave)."""

    iterations: int = 100
    per_call: int = 2
    epsilon: float = GOAL_TOLERANCE
    full_horizon: int = 1000
    reversible: bool = True
    finish_round: bool = True

    @property
    def rounds(self) -> int:
        return -(-self.iterations // self.per_call)


@dataclass(frozen=True)
class GraphSearchJob:
    """One query: graph `points` (source and target among them), the trees to grow and the node each
    grows from, and optionally the prebuilt edges (with plans) to start from (`base`). `knowledge`
    counts a stitched plan's steps against L as the agent will execute it (`executed_steps`; None: its
    plan steps)."""

    search: str
    points: np.ndarray
    source: int
    target: int
    trees: list[TreeJob]
    nodes: list[int]
    settings: SearchSettings = SearchSettings()
    base: list[Edge] | None = None
    knowledge: WorldKnowledge | None = None

    def steps(self, found: Synthesis) -> int:
        """The stitched plan's length as the length limit counts it."""
        return found.steps if self.knowledge is None else self.knowledge.executed_steps(found.plan, found.steps)


@dataclass
class SearchOutcome:
    """success: the stitched plan reaches the target within L. reason: 'fits', 'too long' (a path, over
    L), 'no path' or 'stopped'. plan: the stitched plan (on failure the best effort: the path to the
    reachable node nearest the target); path: graph nodes from source to target."""

    success: bool
    reason: str
    plan: np.ndarray
    path: list[int]
    plan_steps: int
    executed_steps: int
    edges: list[Edge]
    rounds: int
    trees: int
    dead_trees: int
    expansions: int
    samples: int
    sampler_calls: int
    seconds: float
    explored: list[np.ndarray] = field(default_factory=list)
    first_fit_steps: int | None = None         # the first plan that fit, in executed steps (None: none fit)


def run_search(job: GraphSearchJob, trees: Trees, run_id: int,
               should_stop: Callable[[], bool] = lambda: False) -> SearchOutcome:
    """Grow the job's trees in the pool `trees` until a stitched plan fits L, the trees are spent, or a stop."""
    t0 = time.perf_counter()
    s = job.settings
    graph = ConnectivityGraph(job.points, s.epsilon, s.reversible, sinks={job.target})
    for e in job.base or ():
        graph.offer(e.a, e.b, e.plan, e.cost)
    stats = {i: SearchStats() for i in range(len(job.trees))}
    explored: list[np.ndarray] = []
    dead: set[int] = set()
    rounds = 0
    found = graph.synthesize(job.source, job.target) if job.base else None
    walked = None if found is None else job.steps(found)         # each synthesis measured once
    reason = "no path" if found is None else "fits" if walked <= s.full_horizon else "too long"
    reports = canonical_reports(trees, job.trees, s.rounds, s.per_call, run_id) if reason != "fits" else ()
    fitted = None                                     # the round of the first plan that fit
    first_fit = walked if reason == "fits" else None
    finished: set[int] = set()                        # trees that reported done (no further rounds)
    for report in reports:
        rounds = max(rounds, report.round + 1)
        if report.done:
            finished.add(report.tree)
        if report.dead:
            dead.add(report.tree)
        stats[report.tree] = report.stats or stats[report.tree]
        changed = False
        for plan in report.plans:
            changed |= bool(graph.add_plan(job.nodes[report.tree], plan))
            if len(explored) < EXPLORED_MAX:
                explored.append(plan[-101::EXPLORED_STRIDE].astype(np.float32))
        if changed:
            synthesis = graph.synthesize(job.source, job.target)
            steps = None if synthesis is None else job.steps(synthesis)
            if fitted is None and synthesis is not None:
                found, walked = synthesis, steps
                reason = "fits" if walked <= s.full_horizon else "too long"
                if reason == "fits":
                    first_fit = walked
                    if not s.finish_round:
                        break
                    fitted = report.round
            elif synthesis is not None and steps < walked:        # a shorter fitting plan in the same round
                found, walked = synthesis, steps
        if should_stop():
            reason = reason if fitted is not None else "stopped"
            break
        if fitted is not None and finished.issuperset(range(report.tree + 1, len(job.trees))):
            break                                     # the fitting round's last report (none read beyond)
    trees.stop(run_id)
    best = found if found is not None else graph.closest_reachable(job.source, job.target)
    walked = walked if found is not None else job.steps(best)
    total = sum(stats.values(), SearchStats())
    return SearchOutcome(reason == "fits", reason, best.plan, best.path, best.steps, walked,
                         [e.without_plan() for e in graph.edge_list()], rounds, len(job.trees), len(dead),
                         total.expansions, total.samples, total.sampler_calls,
                         time.perf_counter() - t0, explored, first_fit)
