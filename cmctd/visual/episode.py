"""One Visual PointMaze episode in the real MuJoCo env: reset to a query, follow plans of planned
states (estimated position + latent) with the learned inverse dynamics, record what happened.

The planner is given the start frame and the goal frame (OGBench's `info["goal"]`, rendered at the goal)
and sees only frames afterwards: every state is `VisionModel.states` of a frame. Success is the env's own
flag. The true positions (`path`) are recorded for the evaluator and the pictures only.
"""

from __future__ import annotations

import numpy as np

from cmctd.pointmaze.controller import WaypointTracker
from cmctd.pointmaze.episode import start_episode
from cmctd.planning.episode import MAX_EPISODE_STEPS, Episode
from cmctd.search.knowledge import GOAL_TOLERANCE
from cmctd.visual.vision import VisionModel
from cmctd.visual.world import VisualWorld
from cmctd.pointmaze.world import Query

#: After a plan's last state is reached (by estimated position), steps spent holding it at most.
SETTLE_STEPS = 10
#: Below this largest component an action is not scaled to top speed (`top_speed`): the controller's
#: "stay" stays.
STILL = 0.05


def top_speed(action: np.ndarray) -> np.ndarray:
    """`action` [2] scaled so its largest component is 1 (PointMaze's top speed per axis), unless it is
    below `STILL`: the inverse dynamics' direction at full speed."""
    m = float(np.abs(action).max())
    return action / m if m > STILL else action


#: A follow ends when its progress along the plan (the tracker's waypoint) has not advanced for
#: STALL_STEPS steps (the agent is stuck against a wall, or has drifted off the plan): the planner plans
#: again from where the agent is.
STALL_STEPS = 20


class VisualEpisode(Episode):
    """A running episode; its states are `VisionModel.states` of its frames (estimated position, latent)."""

    def __init__(self, world: VisualWorld, query: Query, vision: VisionModel, *, max_steps: int = MAX_EPISODE_STEPS,
                 seed: int = 0, full_speed: bool = True):
        self.world = world.world
        self.query = query
        self.vision = vision
        self.max_steps = max_steps
        self.full_speed = full_speed
        self.env, frame, info = start_episode(world, query, seed, max_steps)    # the paper's protocol: no noise
        u = self.env.unwrapped
        self.goal_frame = np.asarray(info["goal"])
        self.frames: list[np.ndarray] = [frame]
        self.states: list[np.ndarray] = [vision.states(frame[None])[0]]
        self.target = vision.states(self.goal_frame[None])[0]
        self.start_xy = np.array(u.get_xy(), dtype=np.float64)
        self.goal_xy = np.array(u.cur_goal_xy, dtype=np.float64)
        self.path: list[np.ndarray] = [self.start_xy.copy()]
        self.plans: list[np.ndarray] = []

    @property
    def start_state(self) -> np.ndarray:
        return self.states[0]

    def track(self, plan: np.ndarray) -> "LatentTracking":
        """Progress along `plan` [T, D] by estimated position (`WaypointTracker`'s window), and at each step
        the inverse dynamics' action from the last two latents toward the planned latent
        `VisionModel.reach` steps after the one reached (fewer at the plan's end; a plan that ends at
        the goal ends on the goal frame's state); with `full_speed` (default) the action's direction at
        top speed while that target is a full reach ahead (the inverse dynamics regresses the data's
        noisy actions to their mean: as it comes, the agent lags the plan, large executed 3.3x the
        physical minimum and ran out of steps in 6 of 15 runs; at top speed 1.9x, 15 of 15). Done
        `SETTLE_STEPS` after the plan's end, or when progress stalls (`STALL_STEPS`)."""
        if np.linalg.norm(plan[-1, :2] - self.target[:2]) <= GOAL_TOLERANCE:
            # a plan that ends at the goal (by estimated position, within the search's tolerance) is
            # finished on the goal frame itself: its latent places the agent where the frame shows it
            plan = np.vstack([plan, self.target[None]])
        return LatentTracking(self, plan)


class LatentTracking:
    """`VisualEpisode.track`: one plan of estimated positions and latents, tracked from frames."""

    limit = None

    def __init__(self, episode: VisualEpisode, plan: np.ndarray):
        self.episode, self.plan = episode, plan
        self.tracker = WaypointTracker(plan[:, :2])
        self.settle = self.since = self.reached = 0

    def action(self) -> np.ndarray:
        ep, plan, tracker = self.episode, self.plan, self.tracker
        now = ep.states[-1]
        before = ep.states[-2] if len(ep.states) > 1 else now
        tracker.act(now[:2])
        target = min(tracker.index + ep.vision.reach, len(plan) - 1)
        ahead = max(1, target - tracker.index)
        action = ep.vision.action(before[2:], now[2:], plan[target, 2:], ahead)[0]
        if ep.full_speed and ahead >= ep.vision.reach:
            action = top_speed(action)
        return np.clip(action, -1.0, 1.0)

    def observe(self, frame: np.ndarray, terminated: bool) -> bool:
        ep, tracker = self.episode, self.tracker
        ep.frames.append(frame)
        ep.states.append(ep.vision.states(frame[None])[0])
        ep.path.append(np.array(ep.env.unwrapped.get_xy(), dtype=np.float64))
        if tracker.index >= len(self.plan) - 2:
            self.settle += 1
            if self.settle > SETTLE_STEPS:
                return True
        if tracker.index > self.reached:
            self.reached, self.since = tracker.index, 0
        else:
            self.since += 1
            if self.since >= STALL_STEPS:
                return True
        return False
