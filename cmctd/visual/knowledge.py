"""What a visual world's planner knows of its world: free space and speed estimated from the positions
its own estimator reads off the dataset's frames (`cmctd.visual.vision`), never the recorded positions or the
map.

The estimate is `cmctd.pointmaze.occupancy`'s (PointMaze's data knowledge), made from estimated positions, each
episode's median-filtered over `SMOOTH` frames first: the estimator misreads a frame now and then by
several maze cells (on medium's training frames the raw estimates' top per-step jump, the 99.9th
percentile that sets PointMaze's speed limit, was 8.3 where the agent moves 0.2; median-filtered, 1.67),
so the speed limit is read over `SPAN` steps instead. A plan's
estimated positions must stay in the free space its estimator saw the data visit, progress is measured
through it, and goals are compared on estimated positions. The search objective is PointMaze's
`TargetObjective` over states that carry a latent after the position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from cmctd.pointmaze import occupancy
from cmctd.pointmaze.knowledge import Knowledge
from cmctd.pointmaze.objective import TargetObjective
from cmctd.visual.world import VisualWorld


#: Frames of the median filter applied along each episode's estimated positions before the estimate.
SMOOTH = 9


def smoothed_positions(states: np.ndarray) -> np.ndarray:
    """The estimated positions [E, L, 2] of planned-state episodes [E, L, D], median-filtered along time."""
    return ndimage.median_filter(np.asarray(states)[..., :2], size=(1, SMOOTH, 1), mode="nearest")


#: The speed limit is read over this many steps (the SPEED_QUANTILE of the per-axis displacement over
#: SPAN steps, divided by SPAN): a misreading lasts a few frames, a walk at top speed lasts longer.
SPAN = 10
SPEED_QUANTILE = 0.99
#: Misreadings that last longer than the filter leave small islands of "visited" points (large: 15
#: regions, the largest holding 99.2 % of the points); the estimate keeps the largest region, and refuses
#: the data only when that holds less than this share.
MIN_CONNECTED = 0.98


def estimate_from_states(states: np.ndarray) -> occupancy.OccupancyEstimate:
    """Free space and speed of planned-state episodes [E, L, D]' smoothed estimated positions."""
    xy = smoothed_positions(states)
    speed = float(np.quantile(np.abs(xy[:, SPAN:] - xy[:, :-SPAN]).reshape(-1), SPEED_QUANTILE)) / SPAN
    return occupancy.estimate(xy, speed, MIN_CONNECTED)


@dataclass(frozen=True, eq=False)
class VisualKnowledge:
    """world: the visual world; positions: the data knowledge over estimated positions; state_dim: numbers
    per planned state (2 + latent)."""

    world: VisualWorld
    positions: Knowledge
    state_dim: int
    mode: str = "data"

    @property
    def key(self) -> str:
        return self.positions.key

    @property
    def world_name(self) -> str:
        return self.world.name

    @property
    def speed(self) -> float:
        return self.positions.speed

    def steps_from(self, goal, states, tolerance: float = 0.0) -> np.ndarray:
        """`Knowledge.steps_from` on the positions of a state `goal` and of `states` [N, D]."""
        return self.positions.steps_from(np.asarray(goal)[:2], np.asarray(states)[..., :2], tolerance)

    def steps_between(self, states, tolerance: float = 0.0) -> np.ndarray:
        """`Knowledge.steps_between` of the positions of `states` [N, D]."""
        return self.positions.steps_between(np.asarray(states)[..., :2], tolerance)

    @property
    def label(self) -> str:
        return "data: free space and speed from the positions estimated from the dataset's frames"

    @property
    def privileged(self) -> bool:
        return False

    @property
    def paper_agent(self) -> bool:
        return self.positions.paper_agent

    @property
    def warp(self) -> float:
        return self.positions.warp

    @property
    def step_limit(self) -> float | None:
        """The speed limit on a plan's estimated positions (sampling bounds the guided, masked numbers alone)."""
        return self.positions.step_limit

    def describe(self) -> dict:
        return {**self.positions.describe(), "label": self.label, "state_dim": self.state_dim}

    def executed_steps(self, plan: np.ndarray, planned: int) -> int:
        """The plan's own steps (`planned`): it is executed as planned."""
        return planned

    def shortcut(self, plan: np.ndarray) -> np.ndarray:
        """The plan to execute: as planned (the inverse dynamics follows its latents)."""
        return np.asarray(plan, dtype=np.float64)

    def objective(self, spec) -> TargetObjective:
        """The target: the goal frame's state; progress through the estimated free space (`spec.progress
        == "free"`) or in a straight line, on estimated positions (nothing kept across searches)."""
        target = np.asarray(spec.target, dtype=np.float64)[:2]
        distance = (self.positions.distance(target, spec.tolerance) if spec.progress == "free"
                    else lambda xy: np.linalg.norm(np.asarray(xy) - target, axis=-1))
        # the learned controller can wedge the agent where the data never went: plans may leave from there
        return TargetObjective(self.positions, spec, distance, dim=self.state_dim, leave_start=True)
