"""PointMaze's objective for the shared search tree (`cmctd.search.objective.Objective`): a target point
in the plane, also Visual PointMaze's over estimated positions."""

from __future__ import annotations

from typing import Callable

import numpy as np

from cmctd.diffusion.request import SampleRequest, candidates_request
from cmctd.pointmaze.reward import score_plans
from cmctd.search.reward import PlanScores


class TargetObjective:
    """A target point in the plane (PointMaze): candidates guided toward it over the spec's guidance set,
    the plausibility reward of `cmctd.search.reward` under the planner's knowledge, progress by `distance`
    (through known free space, or the straight line). With `dim` > 2 (the visual worlds: an estimated
    position, then a latent) states carry more numbers after the position: the target is a whole state,
    guidance pulls the position alone (the request's mask), everything is judged on the position, and the
    speed limit bounds the masked numbers' steps alone (`cmctd.diffusion.sampling.denoise`). `leave_start`: see
    `cmctd.search.reward.score_plans`."""

    bounded = False

    def __init__(self, knowledge, spec, distance: Callable[[np.ndarray], np.ndarray], dim: int = 2,
                 leave_start: bool = False):
        self.knowledge = knowledge
        self.leave_start = leave_start
        self.spec = spec
        self.dim = dim
        self.state_target = np.asarray(spec.target, dtype=np.float64)
        self.target = self.state_target[:2]
        self._distance = distance

    def request(self, history: np.ndarray, n: int) -> SampleRequest:
        if self.dim == 2:
            return candidates_request(history, self.target, self.spec.guidance, n, self.spec.kind,
                                      self.knowledge.step_limit, final_push=self.spec.final_push)
        mask = np.zeros((n, self.dim))
        mask[:, :2] = 1.0
        return candidates_request(history, self.state_target, self.spec.guidance, n, self.spec.kind,
                                  self.knowledge.step_limit, mask=mask, final_push=self.spec.final_push)

    def world_plans(self, plans: np.ndarray, request: SampleRequest) -> np.ndarray:
        return plans

    def score(self, plans: np.ndarray, request: SampleRequest) -> PlanScores:
        return score_plans(self.knowledge, self.positions(plans), self.target, tolerance=self.spec.tolerance,
                           distance=self._distance, leave_start=self.leave_start)

    def positions(self, states: np.ndarray) -> np.ndarray:
        return np.asarray(states)[..., :2]

    def distance(self, states: np.ndarray) -> np.ndarray:
        return self._distance(self.positions(states))

    def reaches(self, frames: np.ndarray) -> bool:
        return bool((np.linalg.norm(self.positions(frames) - self.target, axis=-1) <= self.spec.tolerance).any())

    def recall(self, request: SampleRequest) -> None:
        return None                   # no plan cache in the maze: every call is sampled

    def remember(self, plans: np.ndarray, request: SampleRequest, scores: PlanScores) -> None:
        pass

    def stats(self) -> dict:
        return {}
