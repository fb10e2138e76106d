"""Plan scores, the record every world's objective gives the search (`Objective.score`), and best-of-N
selection. A world's reward fills them (PointMaze's `cmctd.pointmaze.reward.score_plans`, the cube's
`cmctd.cube.reward.score_cube_plans`): 0 for a physically implausible plan, else (H - t) / H at the first
step t at the target (the paper's §C.4.1, after MCTD). Ties (most plans toward a far goal never arrive)
are broken by how near the plan ends to the target (where it leaves the agent: the next plan starts
there) or at random (`PlanScores.ranking_key`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PlanScores:
    """Per-plan results, each [B]: reward, validity, first arrival step (-1: never), final distance;
    `end`: where each plan's useful part ends (its last frame a node or rollout keeps; None: the whole
    plan; the cube move search cuts a move where its cube is placed and the gripper has let go)."""

    reward: np.ndarray
    valid: np.ndarray
    arrival: np.ndarray
    final_distance: np.ndarray
    closest_distance: np.ndarray
    end: np.ndarray | None = None

    def kept(self, plans: np.ndarray, index: int) -> np.ndarray:
        """Plan `index` of `plans` [B, T, D] up to its `end` (all of it without one), as its own array: a
        view would keep the whole batch alive in the node (or cache) that holds it (500 expansions of
        30 cube candidates held about 380 MB per search that way)."""
        return (plans[index] if self.end is None else plans[index][: int(self.end[index]) + 1]).copy()

    def ranking_key(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """Higher is better: reward first; ties (valid plans that do not arrive) are broken by nearness of
        the plan's end, or at random when `rng` is given (the paper's ties: a search needs the diversity,
        a greedy rollout the progress)."""
        tie = -self.final_distance if rng is None else rng.random(len(self.reward))
        return np.where(self.valid, self.reward * 1e3 + tie, -1e9)


def best_of(scores: PlanScores) -> int:
    """Index of the best plan by `PlanScores.ranking_key`."""
    return int(np.argmax(scores.ranking_key()))
