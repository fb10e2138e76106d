"""What a search tree searches toward, as the world defines it: the seam between the tree and a world.

The tree (`cmctd.search.tree`) is the same for every world; what differs is how candidate plans are asked for,
how they are scored and what "closer" means, and whether a plan found once can stand in for a denoising
call (the cube world's plan cache, `cmctd.cube.plan_cache`). An `Objective` answers those questions for one
tree's target; a world's knowledge makes it (`Knowledge.objective(spec)` for PointMaze). Plans and
states have the world's state dimension D (PointMaze: xy).
"""

from __future__ import annotations

from typing import Callable, Protocol

import numpy as np

from cmctd.diffusion.request import SampleRequest, candidates_request
from cmctd.search.reward import PlanScores, score_plans


class Objective(Protocol):
    #: numbers per state
    dim: int
    #: plans are executed as planned (cube worlds), so no node past the spec's `full_horizon` steps is
    #: expanded and a plan that arrives only after them is no goal (False: PointMaze and visual worlds, whose
    #: plans are shortcut or tracked at top speed, so their planned steps over-count)
    bounded: bool

    def request(self, history: np.ndarray, n: int) -> SampleRequest:
        """`n` candidate plans from the last of `history` [m, D] (the frames that led there)."""
        ...

    def score(self, plans: np.ndarray, request: SampleRequest) -> PlanScores:
        """Scores of candidate plans [B, T, D] (start first), sampled for `request` (row by row: what
        each row was guided toward)."""
        ...

    def distance(self, states: np.ndarray) -> np.ndarray:
        """How far states [..., D] are from the target, on the scale progress is judged by."""
        ...

    def reaches(self, frames: np.ndarray) -> bool:
        """Whether some frame of [T, D] is at the target."""
        ...

    def recall(self, history: np.ndarray) -> np.ndarray | None:
        """A plan [T, D] found before that answers a call from the last of `history` (None: sample)."""
        ...

    def remember(self, plans: np.ndarray, request: SampleRequest, scores: PlanScores) -> None:
        """See the scored candidates of a call (for `recall`)."""
        ...

    def stats(self) -> dict:
        """Counters of the objective's own (added to the search's statistics)."""
        ...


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
                                      self.knowledge.step_limit)
        mask = np.zeros((n, self.dim))
        mask[:, :2] = 1.0
        return candidates_request(history, self.state_target, self.spec.guidance, n, self.spec.kind,
                                  self.knowledge.step_limit, mask=mask)

    def score(self, plans: np.ndarray, request: SampleRequest) -> PlanScores:
        return score_plans(self.knowledge, np.asarray(plans)[..., :2], self.target, tolerance=self.spec.tolerance,
                           distance=self._distance, leave_start=self.leave_start)

    def distance(self, states: np.ndarray) -> np.ndarray:
        return self._distance(np.asarray(states)[..., :2])

    def reaches(self, frames: np.ndarray) -> bool:
        return bool((np.linalg.norm(np.asarray(frames)[..., :2] - self.target, axis=-1) <= self.spec.tolerance).any())

    def recall(self, history: np.ndarray) -> None:
        return None                   # no plan cache in the maze: every call is sampled

    def remember(self, plans: np.ndarray, request: SampleRequest, scores: PlanScores) -> None:
        pass

    def stats(self) -> dict:
        return {}
