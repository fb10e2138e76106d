"""The Online Composer planner: one search tree from the start toward the goal, then execute its plan.

On failure the plan of the node that came closest is executed, so the env still gets an honest try.
The plan is shortcut through the known free space (`Knowledge.shortcut`) before execution unless
`shortcut=False`. What the planner knows of the world is its `knowledge`, never the episode's world.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from cmctd.execution import Episode
from cmctd.knowledge import Knowledge
from cmctd.planner import Planner, SearchTrace, Solution
from cmctd.sampler import Sampler
from cmctd.tree import SearchSpec, SearchTree


class OnlineComposer(Planner):
    """`spec` carries everything but the target, which each episode supplies."""

    name = "online"

    def __init__(self, sampler: Sampler, spec: SearchSpec, knowledge: Knowledge, *, shortcut: bool = True):
        self.sampler = sampler
        self.spec = spec
        self.knowledge = knowledge
        self.shortcut = shortcut

    def solve(self, episode: Episode, rng: np.random.Generator) -> Solution:
        spec = replace(self.spec, target=tuple(map(float, episode.target)))
        tree = SearchTree(self.knowledge, episode.start_state, spec)
        tree.grow(self.sampler, rng)
        result = tree.result()
        plan = result.plan if result.success else tree.plan(tree.best_node())
        if self.shortcut:
            plan = self.knowledge.shortcut(plan)
        episode.follow(plan)
        stats = {"search_success": result.success, "reason": result.reason, "expansions": result.expansions,
                 "sampler_calls": result.sampler_calls, "samples": result.samples,
                 "search_seconds": round(result.seconds, 3), "nodes": result.nodes,
                 "plan_steps": int(len(plan) - 1), **tree.objective.stats()}
        return Solution(stats, SearchTrace(tuple(tree.plans())))
