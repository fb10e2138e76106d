"""One Visual PointMaze episode in the real MuJoCo env: reset to a query, follow plans of planned
states (estimated position + latent) with the learned inverse dynamics, record what happened.

The planner is given the start frame and the goal frame (OGBench's `info["goal"]`, rendered at the goal)
and sees only frames afterwards: every state is `VisionModel.states` of a frame. Success is the env's own
flag. The true positions (`path`) are recorded for the evaluator and the pictures only.
"""

from __future__ import annotations

import time

import numpy as np

from cmctd.pointmaze.controller import WaypointTracker
from cmctd.planning.episode import MAX_EPISODE_STEPS, EpisodeClock, FollowResult
from cmctd.pointmaze.maze import GOAL_TOLERANCE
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


class VisualEpisode(EpisodeClock):
    """A running episode; planners call `follow` with plans [T, 2 + latent] from the current state."""

    def __init__(self, world: VisualWorld, query: Query, vision: VisionModel, *, max_steps: int = MAX_EPISODE_STEPS,
                 seed: int = 0, full_speed: bool = True):
        self.world = world.world
        self.query = query
        self.vision = vision
        self.max_steps = max_steps
        self.full_speed = full_speed
        self.env = world.make_env(max_episode_steps=max_steps, add_noise_to_goal=False)
        u = self.env.unwrapped
        options = dict(task_info=dict(init_ij=query.start_ij, goal_ij=query.goal_ij))
        state = np.random.get_state()          # OGBench's reset draws from numpy's global generator
        np.random.seed(seed)
        try:
            _, info = self.env.reset(seed=seed, options=options)
        finally:
            np.random.set_state(state)
        u.set_xy(np.asarray(query.start_xy))   # the paper's protocol: no start noise
        frame = u.get_ob()
        self.goal_frame = np.asarray(info["goal"])
        self.frames: list[np.ndarray] = [frame]
        self.states: list[np.ndarray] = [vision.states(frame[None])[0]]
        self.target = vision.states(self.goal_frame[None])[0]
        self.start_xy = np.array(u.get_xy(), dtype=np.float64)
        self.goal_xy = np.array(u.cur_goal_xy, dtype=np.float64)
        self.path: list[np.ndarray] = [self.start_xy.copy()]
        self.plans: list[np.ndarray] = []
        self.steps = 0
        self.success = False
        self.exec_time = 0.0

    @property
    def start_state(self) -> np.ndarray:
        return self.states[0]

    def follow(self, plan: np.ndarray, max_steps: int | None = None) -> FollowResult:
        """Track `plan` [T, D]: progress along it by estimated position (`WaypointTracker`'s window), and
        at each step the inverse dynamics' action from the last two latents toward the planned latent
        `VisionModel.reach` steps after the one reached (fewer at the plan's end; a plan that ends at
        the goal ends on the goal frame's state); with `full_speed` (default) the action's direction at
        top speed while that target is a full reach ahead (the inverse dynamics regresses the data's
        noisy actions to their mean: as it comes, the agent lags the plan, large executed 3.3x the
        physical minimum and ran out of steps in 6 of 15 runs; at top speed 1.9x, 15 of 15). Stops at
        success, at the episode limit, `SETTLE_STEPS` after the plan's end, or when progress stalls
        (`STALL_STEPS`)."""
        t0 = time.perf_counter()
        plan = np.asarray(plan, dtype=np.float64)
        self.plans.append(plan)
        if np.linalg.norm(plan[-1, :2] - self.target[:2]) <= GOAL_TOLERANCE:
            # a plan that ends at the goal (by estimated position, within the search's tolerance) is
            # finished on the goal frame itself: its latent places the agent where the frame shows it
            plan = np.vstack([plan, self.target[None]])
        tracker = WaypointTracker(plan[:, :2])
        budget = self.steps_left if max_steps is None else min(max_steps, self.steps_left)
        taken = settle = since = reached = 0
        u = self.env.unwrapped
        while taken < budget and not self.success:
            now = self.states[-1]
            before = self.states[-2] if len(self.states) > 1 else now
            tracker.act(now[:2])
            target = min(tracker.index + self.vision.reach, len(plan) - 1)
            ahead = max(1, target - tracker.index)
            action = self.vision.action(before[2:], now[2:], plan[target, 2:], ahead)[0]
            if self.full_speed and ahead >= self.vision.reach:
                action = top_speed(action)
            frame, _, _, _, info = self.env.step(np.clip(action, -1.0, 1.0))
            self.frames.append(frame)
            self.states.append(self.vision.states(frame[None])[0])
            self.path.append(np.array(u.get_xy(), dtype=np.float64))
            taken += 1
            self.steps += 1
            self.success = bool(info.get("success", 0.0))
            if tracker.index >= len(plan) - 2:
                settle += 1
                if settle > SETTLE_STEPS:
                    break
            if tracker.index > reached:
                reached, since = tracker.index, 0
            else:
                since += 1
                if since >= STALL_STEPS:
                    break
        self.exec_time += time.perf_counter() - t0
        return FollowResult(taken, self.success)
