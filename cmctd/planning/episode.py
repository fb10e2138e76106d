"""One episode in the real MuJoCo env: reset to a query, follow plans, record what happened.

Follows the paper's protocol by default (start and goal noise removed, 1000 steps, success = the env's
own success flag); `noisy=True` keeps OGBench's noisy start and goal, drawn from a seeded generator.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from cmctd.pointmaze.controller import WaypointTracker
from cmctd.pointmaze.world import Query, World

MAX_EPISODE_STEPS = 1000


@dataclass(frozen=True)
class FollowResult:
    """What one `Episode.follow` call did: env steps taken and whether the goal was reached."""

    steps: int
    success: bool


class EpisodeClock:
    """What every world's episode shares: its step count against the limit, success, and its env."""

    max_steps: int
    steps: int = 0
    success: bool = False

    @property
    def steps_left(self) -> int:
        return self.max_steps - self.steps

    @property
    def done(self) -> bool:
        return self.success or self.steps >= self.max_steps

    def close(self) -> None:
        self.env.close()


class Episode(EpisodeClock):
    """A running episode. Planners call `follow` (open loop: once; replanning: repeatedly)."""

    def __init__(self, world: World, query: Query, *, max_steps: int = MAX_EPISODE_STEPS,
                 noisy: bool = False, seed: int = 0):
        self.world = world
        self.query = query
        self.max_steps = max_steps
        self.env = world.make_env(max_episode_steps=max_steps, add_noise_to_goal=noisy)
        u = self.env.unwrapped
        options = dict(task_info=dict(init_ij=query.start_ij, goal_ij=query.goal_ij))
        # OGBench draws start (and goal) noise from the global numpy RNG: seed it, then restore it.
        state = np.random.get_state()
        np.random.seed(seed)
        try:
            ob, _ = self.env.reset(seed=seed, options=options)
        finally:
            np.random.set_state(state)
        if not noisy:
            u.set_xy(np.asarray(query.start_xy))
            ob = u.get_ob()
        self.start_xy = np.array(ob[:2], dtype=np.float64)
        self.goal_xy = np.array(u.cur_goal_xy, dtype=np.float64)
        self.path: list[np.ndarray] = [self.start_xy.copy()]
        self.plans: list[np.ndarray] = []
        self.steps = 0
        self.success = False
        self.exec_time = 0.0

    @property
    def xy(self) -> np.ndarray:
        return self.path[-1].copy()

    # what planners read of any world's episode (a cube episode has the same three)
    @property
    def start_state(self) -> np.ndarray:
        return self.start_xy

    @property
    def target(self) -> np.ndarray:
        return self.goal_xy

    @property
    def states(self) -> list[np.ndarray]:
        """The states the agent has been in so far (here: its positions)."""
        return self.path

    def follow(self, plan: np.ndarray, max_steps: int | None = None) -> FollowResult:
        """Track `plan` [T, 2] from the current state for at most `max_steps` env steps.

        Stops at success, at the episode limit, or when the plan's end is reached.
        """
        t0 = time.perf_counter()
        plan = np.asarray(plan, dtype=np.float64)
        self.plans.append(plan)
        tracker = WaypointTracker(plan)
        budget = self.steps_left if max_steps is None else min(max_steps, self.steps_left)
        taken = 0
        while taken < budget and not self.success:
            xy = self.path[-1]
            ob, _, terminated, truncated, info = self.env.step(tracker.act(xy))
            new = np.array(ob[:2], dtype=np.float64)
            self.path.append(new)
            taken += 1
            self.steps += 1
            self.success = bool(info.get("success", 0.0))
            if tracker.finished(new, float(np.abs(new - xy).max())):
                break
        self.exec_time += time.perf_counter() - t0
        return FollowResult(taken, self.success)
