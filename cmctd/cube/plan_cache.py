"""The plan cache of the cube search (paper, appendix on robot arm manipulation): successful one-cube
moves, reused when the same move is asked for again.

A move is (the cube it moves, the planned state it starts from, the cube's goal). A plan found by any
sampling call of the search (an expansion's best-of-N or a fast-replanning rollout) whose guided cube
ends at its goal, and which the objective judges valid, is stored; a later call for the same cube from
a start within `epsilon` (L2 over the whole planned state) toward a goal within `epsilon` gets the
stored plan instead of a denoising call. Within one search the same move recurs: a rollout explores a
child's next move, and the child's own expansion later asks for the same move from the same state.
The reused plan is shifted onto the new start (by less than `epsilon`) and every other cube is held
where it is, as the reference code does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: How near two starts (and two goals) must be for a move to be reused: metres, L2.
PLAN_CACHE_EPSILON = 0.01


@dataclass(frozen=True)
class CachedMove:
    cube: int
    start: np.ndarray       # [D] planned state
    goal: np.ndarray        # [3] the cube's goal
    plan: np.ndarray        # [T, D], plan[0] == start


class PlanCache:
    """Successful moves of one search; `hits` and `stored` count its use."""

    def __init__(self, epsilon: float = PLAN_CACHE_EPSILON):
        self.epsilon = epsilon
        self.moves: dict[int, list[CachedMove]] = {}
        self.hits = 0
        self.stored = 0

    def find(self, cube: int, start: np.ndarray, goal: np.ndarray) -> CachedMove | None:
        for move in self.moves.get(cube, ()):
            if (np.linalg.norm(move.start - start) <= self.epsilon
                    and np.linalg.norm(move.goal - goal) <= self.epsilon):
                return move
        return None

    def add(self, cube: int, plan: np.ndarray, goal: np.ndarray) -> None:
        """Store a successful move of `cube` (unless an equivalent one is stored)."""
        plan = np.asarray(plan, dtype=np.float64)
        goal = np.asarray(goal, dtype=np.float64)
        if self.find(cube, plan[0], goal) is None:
            self.moves.setdefault(cube, []).append(CachedMove(cube, plan[0].copy(), goal.copy(), plan.copy()))
            self.stored += 1

    def stats(self) -> dict:
        return {"cache_hits": self.hits, "cache_stored": self.stored}
