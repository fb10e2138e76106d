"""The plan cache of the cube search (paper, appendix on robot arm manipulation): successful one-cube
moves, reused when the same move is asked for again.

A move is (the cube it moves, its key, the cube's goal). A plan found by any sampling call of the search
(an expansion's best-of-N or a fast-replanning rollout) whose guided cube ends at its goal, and which
the objective judges valid, is stored; in a later call, the rows that ask for the same cube from a key
within `epsilon` (L2) toward a goal within `epsilon` get the stored plan, only the other rows are
denoised (a call with none left is not sent), and the best row is chosen as without the cache. The key is the
objective's: the move search's is the moved cube's start (the paper's object-wise cache: moving a cube
from here to there is the same move whatever the other cubes and the arm are doing, so a search that
tries the moves in another order, or from a node where the arm rests elsewhere, reuses it; the move is
then rebuilt from the new state and scored again there); the whole-configuration search's is the
planned state it starts from. Every other cube is held where it is, as the reference code does.
A cache serves one search: the next search of an episode starts after a move that may have failed in
execution, whose cube still stands at the stored move's start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: How near two starts (and two goals) must be for a move to be reused: metres, L2.
PLAN_CACHE_EPSILON = 0.01


@dataclass(frozen=True)
class CachedMove:
    cube: int
    key: np.ndarray         # what the move starts from, as the objective keys it
    goal: np.ndarray        # [3] the cube's goal
    plan: np.ndarray        # [T, D]


class PlanCache:
    """Successful moves of one search; `hits` and `stored` count its use."""

    def __init__(self, epsilon: float = PLAN_CACHE_EPSILON):
        self.epsilon = epsilon
        self.moves: dict[int, list[CachedMove]] = {}
        self.hits = 0
        self.stored = 0

    def find(self, cube: int, key: np.ndarray, goal: np.ndarray) -> CachedMove | None:
        for move in self.moves.get(cube, ()):
            if (np.linalg.norm(move.key - key) <= self.epsilon
                    and np.linalg.norm(move.goal - goal) <= self.epsilon):
                return move
        return None

    def add(self, cube: int, plan: np.ndarray, goal: np.ndarray, key: np.ndarray | None = None) -> None:
        """Store a successful move of `cube` under `key` (default: the plan's first state), unless an
        equivalent one is stored."""
        plan = np.asarray(plan, dtype=np.float64)
        goal = np.asarray(goal, dtype=np.float64)
        key = plan[0] if key is None else np.asarray(key, dtype=np.float64)
        if self.find(cube, key, goal) is None:
            self.moves.setdefault(cube, []).append(CachedMove(cube, key.copy(), goal.copy(), plan.copy()))
            self.stored += 1

    def stats(self) -> dict:
        return {"cache_hits": self.hits, "cache_stored": self.stored}
