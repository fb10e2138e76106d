"""The ant expert: the scripted gait (`cmctd.antmaze.gait`) steered through the maze by OGBench's rule.

Every step the commanded direction is the unit vector from the ant's xy to the centre of the BFS next
cell toward the goal cell (the centre of the ant's own cell once it is in the goal cell), as OGBench's
`get_oracle_subgoal` gives it to its SAC expert; OGBench's Gaussian action noise (0.2 for the ant) is
added and the action clipped to [-1, 1]. It reads the map and the true position: it serves the data
generator, the evaluator's step reference and the `expert` planner only (privileged).
"""

from __future__ import annotations

import numpy as np

from cmctd.antmaze.gait import GAIT, Gait
from cmctd.pointmaze.world import World

#: OGBench's action noise for the ant datasets.
ACTION_NOISE = 0.2


class AntExpert:
    """One episode's expert: its gait's phase clock runs from its creation."""

    def __init__(self, maze: World, goal_ij, noise: float = 0.0, rng: np.random.Generator | None = None,
                 gait: Gait = GAIT):
        self.maze, self.noise, self.gait = maze, noise, gait
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.goal_ij = tuple(map(int, goal_ij))
        self.t = 0

    def direction(self, xy: np.ndarray) -> np.ndarray:
        """OGBench's steering: toward the BFS next cell's centre (unit vector)."""
        g = self.maze.geometry
        cell = tuple(map(int, g.xy_to_ij(xy)))
        target = g.next_cell(cell, self.goal_ij) if g.is_free_cell(cell) else self.goal_ij
        d = g.ij_to_xy(target) - np.asarray(xy, dtype=np.float64)
        return d / (np.linalg.norm(d) + 1e-6)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The action [8] at this step from observation [29]; advances the phase clock."""
        action = self.gait.toward(obs, self.direction(obs[:2]), self.t)
        self.t += 1
        if self.noise:
            action = action + self.rng.normal(0.0, self.noise, action.shape)
        return np.clip(action, -1.0, 1.0)
