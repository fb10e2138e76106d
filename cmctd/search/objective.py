"""What a search tree searches toward, as the world defines it: the seam between the tree and a world.

The tree (`cmctd.search.tree`) is the same for every world; what differs is how candidate plans are asked for,
how they are scored and what "closer" means, and whether a plan found once can stand in for a denoising
call (the cube world's plan cache, `cmctd.cube.plan_cache`). An `Objective` answers those questions for one
tree's target; a world's knowledge makes it (`WorldKnowledge.objective(spec)`; PointMaze's is
`cmctd.pointmaze.objective.TargetObjective`). Plans and
states have the world's state dimension D (PointMaze: xy).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from cmctd.diffusion.request import SampleRequest
from cmctd.search.reward import PlanScores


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

    def world_plans(self, plans: np.ndarray, request: SampleRequest) -> np.ndarray:
        """Sampled plans [B, T, d] in the world's states [B, T, D] (the identity where the model plans the
        world's whole state; the cube move search's model plans one cube with the arm)."""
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
