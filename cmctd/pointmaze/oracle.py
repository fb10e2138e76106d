"""The oracle planner: the BFS cell path, through cell centres, spaced at the speed limit.

It uses no learning and reads the env's map (privileged: a check of the worlds, the controller and the
harness, not a planner under the data-only rule): 100 % success with it proves them.
"""

from __future__ import annotations

import numpy as np

from cmctd.planning.episode import Episode
from cmctd.pointmaze.maze import STEP, MazeGeometry
from cmctd.pointmaze.paths import densify
from cmctd.planning.planner import Planner, Solution


def oracle_plan(geometry: MazeGeometry, start_xy, goal_xy, step: float = STEP) -> np.ndarray:
    """Start -> centres of the BFS cell path -> goal, `step` apart per axis (default: the point's speed
    limit)."""
    start_xy = np.asarray(start_xy, dtype=np.float64)
    goal_xy = np.asarray(goal_xy, dtype=np.float64)
    cells = geometry.cell_path(geometry.xy_to_ij(start_xy), geometry.xy_to_ij(goal_xy))
    return densify(np.concatenate([start_xy[None], geometry.ij_to_xy(cells), goal_xy[None]]), step)


class OraclePlanner(Planner):
    """Open loop: one oracle plan, executed once."""

    name = "oracle"
    knowledge = None

    def solve(self, episode: Episode, rng: np.random.Generator) -> Solution:
        plan = oracle_plan(episode.world.geometry, episode.start_xy, episode.goal_xy)
        episode.follow(plan)
        return Solution({"plan_length": int(len(plan) - 1)})
