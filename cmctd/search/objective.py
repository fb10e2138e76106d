"""What a search tree searches toward, as the world defines it: the seam between the tree and a world.

The tree (`cmctd.search.tree`) is the same for every world; what differs is how candidate plans are asked for,
how they are scored and what "closer" means, and whether a plan found once can stand in for a denoising
call (the cube world's plan cache, `cmctd.cube.plan_cache`). An `Objective` answers those questions for one
tree's target; a world's knowledge makes it (`WorldKnowledge.objective(spec)`; PointMaze's is
`cmctd.pointmaze.objective.TargetObjective`). Plans and
states have the world's state dimension D (PointMaze: xy).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from cmctd.diffusion.request import SampleRequest
from cmctd.search.reward import PlanScores


@dataclass(frozen=True)
class Recalled:
    """The rows of a request that an objective answered from memory (the cube world's plan cache): one
    world plan [T_i, D] in `plans` for each row where `answered` [B] is set, in order; the other rows are
    still sampled, as `rest` (None: every row answered, no call). A call keeps all its rows, so the best
    of them is chosen as it would be without the memory."""

    answered: np.ndarray
    plans: tuple[np.ndarray, ...]
    rest: SampleRequest | None

    @classmethod
    def of(cls, request: SampleRequest, rows: list) -> "Recalled | None":
        """From one entry per row of `request`: a recalled plan [T_i, D] or None (sample it); None when
        no row is answered."""
        answered = np.array([row is not None for row in rows], dtype=bool)
        if not answered.any():
            return None
        return cls(answered, tuple(row for row in rows if row is not None),
                   None if answered.all() else request.take(~answered))

    def merge(self, sampled: np.ndarray | None) -> np.ndarray:
        """All rows [B, T, D]: the answered ones and `sampled` [B - k, T', D] (plans of `rest`), in the
        request's order, each held at its last frame to the longest one's length."""
        rows = list(self.plans) + ([] if sampled is None else list(np.asarray(sampled)))
        length = max(len(row) for row in rows)
        rows = [np.concatenate([row, np.repeat(row[-1:], length - len(row), axis=0)]) for row in rows]
        order = np.r_[np.flatnonzero(self.answered), np.flatnonzero(~self.answered)]
        out = np.empty((len(rows), length, rows[0].shape[-1]), dtype=np.result_type(*rows))
        out[order] = np.stack(rows)
        return out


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

    def positions(self, states: np.ndarray) -> np.ndarray:
        """Where states [..., D] put what moves, [..., P] in world units (PointMaze: xy; cubes: the effector
        and the cubes): the ground novelty (`cmctd.search.novelty`) is measured on."""
        ...

    def distance(self, states: np.ndarray) -> np.ndarray:
        """How far states [..., D] are from the target, on the scale progress is judged by."""
        ...

    def reaches(self, frames: np.ndarray) -> bool:
        """Whether some frame of [T, D] is at the target."""
        ...

    def recall(self, request: SampleRequest) -> Recalled | None:
        """The rows of `request` that plans found before answer (None: sample them all)."""
        ...

    def remember(self, plans: np.ndarray, request: SampleRequest, scores: PlanScores) -> None:
        """See the scored candidates of a call (for `recall`)."""
        ...

    def stats(self) -> dict:
        """Counters of the objective's own (added to the search's statistics)."""
        ...
