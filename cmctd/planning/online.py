"""The Online Composer planner: one search tree from the start toward the goal, then execute its plan.

On failure the plan of the node that came closest is executed, so the env still gets an honest try.
The plan is shortcut through the known free space (`Knowledge.shortcut`) before execution unless
`shortcut=False`. With `retry` (the cube worlds, where the controller may drop a cube the plan carried),
a run that ends short of the goal searches again from where it stopped, with the executed tail as the
new root's history, while the episode has steps left (also after a search that found no move: the next
draws other seeds from where the arm has settled). A follow that leaves the perceived state as it was
(no step taken, or a point at rest given a plan with no move) ends the loop: the next search would ask
the same question from the same state, and a giant run made 724 such searches in its 1 000 steps. With
`execute`, each search's plan is followed for that many steps only and the next search starts from
where it left off, until the episode ends (MCTD-Replan's loop). What the planner knows of the world is
its `knowledge`, never the episode's world.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from cmctd.planning.episode import Episode
from cmctd.search.knowledge import WorldKnowledge
from cmctd.planning.planner import Planner, SearchTrace, Solution
from cmctd.diffusion.sampler import Sampler
from cmctd.search.tree import SearchSpec, SearchTree


class OnlineComposer(Planner):
    """`spec` carries everything but the target, which each episode supplies."""

    name = "online"

    def __init__(self, sampler: Sampler, spec: SearchSpec, knowledge: WorldKnowledge, *, shortcut: bool = True,
                 retry: bool = False, execute: int | None = None, name: str = "online"):
        self.name = name
        self.execute = execute
        self.sampler = sampler
        self.spec = spec
        self.knowledge = knowledge
        self.shortcut = shortcut
        self.retry = retry

    def solve(self, episode: Episode, rng: np.random.Generator) -> Solution:
        spec = replace(self.spec, target=tuple(map(float, episode.target)))
        totals = {"expansions": 0, "sampler_calls": 0, "samples": 0, "search_seconds": 0.0, "nodes": 0,
                  "plan_steps": 0}
        plans: list[np.ndarray] = []
        objective: dict[str, float] = {}            # the objectives' own counts (a plan cache's), summed
        searches = 0
        while True:
            # a history token's frames and the state they end at, as the replanning loop stitches
            history = np.array(episode.states[-(self.sampler.frame_stack + 1):]) if searches else None
            if self.retry:                  # a search plans the steps the episode has left
                spec = replace(spec, full_horizon=episode.steps_left)
            tree = SearchTree(self.knowledge, episode.states[-1], spec, history=history)
            tree.grow(self.sampler, rng)
            result = tree.result()
            plan = result.plan if result.success else tree.plan(tree.best_node())
            if history is not None:
                plan = plan[len(history) - 1:]                   # from the current state on
            if self.shortcut:
                plan = self.knowledge.shortcut(plan)
            followed = episode.follow(plan, max_steps=self.execute)
            searches += 1
            plans += tree.plans()
            for key, value in (("expansions", result.expansions), ("sampler_calls", result.sampler_calls),
                               ("samples", result.samples), ("search_seconds", result.seconds),
                               ("nodes", result.nodes), ("plan_steps", len(plan) - 1)):
                totals[key] += value
            for key, value in tree.objective.stats().items():
                objective[key] = objective.get(key, 0) + value
            if not (self.retry or self.execute) or episode.done or followed.stuck:
                break                # (a search that found no move still lets the arm settle: steps pass)
        stats = {"search_success": result.success, "reason": result.reason, **totals,
                 "search_seconds": round(totals["search_seconds"], 3), "searches": searches,
                 **objective}
        return Solution(stats, SearchTrace(tuple(plans)))
