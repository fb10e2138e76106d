"""The Replan baseline (paper appendix B): plan one horizon toward the goal, execute part, replan.

Each round samples `samples` candidate plans from where the agent is (the executed path's tail is the
history, so each plan is stitched onto what happened), keeps the best by reward, and executes its first
`execute` steps in the env (shortcut first, as the composers do, unless `shortcut=False`). No search
across rounds: this is the myopic planner the composers beat.
"""

from __future__ import annotations

import numpy as np

from cmctd.planning.episode import Episode
from cmctd.search.knowledge import WorldKnowledge
from cmctd.search.knowledge import GOAL_TOLERANCE
from cmctd.diffusion.model import PlannerModel
from cmctd.planning.planner import Planner, Solution
from cmctd.search.reward import best_of
from cmctd.diffusion.request import DEFAULT_STEPS
from cmctd.diffusion.sampling import denoise, draw_noise
from cmctd.search.tree import SearchSpec

EXECUTE_STEPS = 50


class ReplanPlanner(Planner):
    """Closed loop: best-of-`samples` plans over the guidance set, `execute` steps each round."""

    name = "replan"

    def __init__(self, model: PlannerModel, knowledge: WorldKnowledge, *, scales: tuple[float, ...], samples: int = 1,
                 steps: int = DEFAULT_STEPS, execute: int = EXECUTE_STEPS, shortcut: bool = True,
                 tolerance: float = GOAL_TOLERANCE, final_push: bool = True):
        self.knowledge = knowledge
        self.final_push = final_push
        self.shortcut = shortcut
        self.model = model
        self.samples = samples
        self.steps = steps
        self.execute = execute
        self.tolerance = tolerance
        self.scales = tuple(scales)

    def _scales(self) -> tuple[float, ...]:
        """One sample: the set's middle level; several: spread over the set."""
        return (self.scales[len(self.scales) // 2],) if self.samples == 1 else tuple(self.scales)

    def solve(self, episode: Episode, rng: np.random.Generator) -> Solution:
        knowledge = self.knowledge
        # what the world's knowledge makes of the goal: candidate requests and scores (no search: the
        # straight line breaks ties between plans that do not arrive, as MCTD's replanning does)
        objective = knowledge.objective(SearchSpec(target=tuple(map(float, episode.target)), guidance=self._scales(),
                                                   tolerance=self.tolerance, progress="straight",
                                                   final_push=self.final_push))
        rounds = 0
        while not episode.done:
            history = np.array(episode.states[-(self.model.config.frame_stack + 1):])
            request = objective.request(history, self.samples)
            plans = objective.world_plans(denoise(self.model, request, draw_noise(self.model, self.samples, rng),
                                                  self.steps), request)
            scores = objective.score(plans, request)
            best = scores.kept(plans, best_of(scores))
            if self.shortcut:
                best = knowledge.shortcut(best)
            rounds += 1
            result = episode.follow(best, max_steps=self.execute)
            if result.steps == 0:  # cannot happen unless the episode is over; guard against a stall
                break
        return Solution({"rounds": rounds, "samples": rounds * self.samples})


class DiffusionForcingPlanner(ReplanPlanner):
    """One guided plan at a time, executed whole: the replanning loop with one sample and no early replan."""

    name = "df"
