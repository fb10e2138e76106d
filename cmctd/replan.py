"""The Replan baseline (paper appendix B): plan one horizon toward the goal, execute part, replan.

Each round samples `samples` candidate plans from where the agent is (the executed path's tail is the
history, so each plan is stitched onto what happened), keeps the best by reward, and executes its first
`execute` steps in the env (shortcut first, as the composers do, unless `shortcut=False`). No search
across rounds: this is the myopic planner the composers beat.
"""

from __future__ import annotations

import numpy as np

from cmctd.execution import Episode
from cmctd.guidance import guidance_set
from cmctd.knowledge import Knowledge
from cmctd.model import PlannerModel
from cmctd.planner import Planner, Solution
from cmctd.reward import best_of, score_plans
from cmctd.request import DEFAULT_STEPS, candidates_request
from cmctd.sampling import denoise, draw_noise

EXECUTE_STEPS = 50


class ReplanPlanner(Planner):
    """Closed loop: best-of-`samples` plans over the guidance set, `execute` steps each round."""

    name = "replan"

    def __init__(self, model: PlannerModel, knowledge: Knowledge, *, samples: int = 1, steps: int = DEFAULT_STEPS,
                 execute: int = EXECUTE_STEPS, scales: tuple[float, ...] | None = None, shortcut: bool = True):
        self.knowledge = knowledge
        self.shortcut = shortcut
        self.model = model
        self.samples = samples
        self.steps = steps
        self.execute = execute
        self.scales = scales if scales is not None else guidance_set(model.maze)

    def _scales(self) -> tuple[float, ...]:
        """One sample: the set's middle level; several: spread over the set."""
        return (self.scales[len(self.scales) // 2],) if self.samples == 1 else tuple(self.scales)

    def solve(self, episode: Episode, rng: np.random.Generator) -> Solution:
        knowledge = self.knowledge
        rounds = 0
        while not episode.done:
            history = np.array(episode.path[-(self.model.config.frame_stack + 1):])
            request = candidates_request(history, episode.goal_xy, self._scales(), self.samples,
                                         limit=knowledge.step_limit)
            plans = denoise(self.model, request, draw_noise(self.model, self.samples, rng), self.steps)
            best = plans[best_of(score_plans(knowledge, plans, episode.goal_xy))]
            if self.shortcut:
                best = knowledge.shortcut(best)
            rounds += 1
            result = episode.follow(best, max_steps=self.execute)
            if result.steps == 0:  # cannot happen unless the episode is over; guard against a stall
                break
        return Solution({"rounds": rounds, "samples": rounds * self.samples})
