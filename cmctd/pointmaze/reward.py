"""The plan reward of planar worlds (PointMaze; Visual PointMaze on estimated positions), the paper's
§C.4.1 after MCTD.

A plan is physically implausible, reward 0, if before it reaches the target any step between consecutive
states moves more than the knowledge's warp threshold per axis (MCTD's "warp" test: 1.0 in the paper
mode; 1.25 x the dataset's speed limit otherwise), or — our addition, in the data and map modes — a step
leaves the free space the planner knows (`cmctd.pointmaze.knowledge`). Otherwise the reward is (H - t) / H
at the first step t within `tolerance` of the target, and 0 if it never gets there.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from cmctd.search.knowledge import GOAL_TOLERANCE
from cmctd.search.reward import PlanScores


def score_plans(knowledge, plans: np.ndarray, targets: np.ndarray, *,
                tolerance: float = GOAL_TOLERANCE, horizon: int | None = None,
                distance: Callable[[np.ndarray], np.ndarray] | None = None,
                leave_start: bool = False) -> PlanScores:
    """Scores of plans [B, T, 2] (start first) toward targets [B, 2] (or one [2]), judged by `knowledge`
    (its `warp` and `blocked`: a `cmctd.pointmaze.knowledge.Knowledge`). Arrival is judged in
    straight-line distance (as the env judges success); the final and closest distances are measured by
    `distance` (xy [..., 2] -> distance to the one target) when given, e.g. a `TravelDistance`. With
    `leave_start`, a plan that starts outside the known free space is judged from its first state inside
    it (the agent may have got where the data never went, e.g. wedged into a corner: it may leave)."""
    plans = np.asarray(plans, dtype=np.float64)
    b, t, _ = plans.shape
    horizon = t - 1 if horizon is None else horizon
    targets = np.broadcast_to(np.asarray(targets, dtype=np.float64), (b, 2))
    dist = np.linalg.norm(plans - targets[:, None], axis=-1)                  # [B, T]
    reached = dist <= tolerance
    arrival = np.where(reached.any(axis=1), reached.argmax(axis=1), -1)
    upto = np.where(arrival >= 0, arrival, t - 1)                              # judge steps before arrival
    jumps = np.abs(np.diff(plans, axis=1)).max(axis=-1) > knowledge.warp       # [B, T-1]
    walls = knowledge.blocked(plans[:, :-1], plans[:, 1:])                     # [B, T-1]
    if leave_start:
        entered = np.logical_or.accumulate(~knowledge.blocked(plans, plans), axis=1)   # [B, T]
        walls &= entered[:, :-1]
    step_idx = np.arange(t - 1)[None]
    bad = ((jumps | walls) & (step_idx < upto[:, None])).any(axis=1)
    valid = ~bad
    reward = np.where(valid & (arrival >= 0), (horizon - arrival) / horizon, 0.0)
    far = dist if distance is None else distance(plans)
    return PlanScores(reward, valid, arrival, far[:, -1], far.min(axis=1))
