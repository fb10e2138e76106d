"""One PointMaze episode: reset to a query, plans of positions tracked by the waypoint tracker.

Follows the paper's protocol by default (start and goal noise removed, 1000 steps, success = the env's
own success flag); `noisy=True` keeps OGBench's noisy start and goal, drawn from a seeded generator.
"""

from __future__ import annotations

import numpy as np

from cmctd.planning.episode import MAX_EPISODE_STEPS, Episode
from cmctd.pointmaze.controller import WaypointTracker
from cmctd.pointmaze.world import Query, World


def reset_to(env, query: Query, seed: int) -> tuple[np.ndarray, dict]:
    """Reset `env` to `query`'s cells (`reset_cells`)."""
    return reset_cells(env, query.start_ij, query.goal_ij, seed)


def reset_cells(env, start_ij, goal_ij, seed: int) -> tuple[np.ndarray, dict]:
    """Reset a maze env to start and goal cells with OGBench's own reset; its start (and goal) noise comes
    from numpy's global generator: seeded with `seed` here, then restored. Returns the reset's
    observation and info."""
    options = dict(task_info=dict(init_ij=tuple(map(int, start_ij)), goal_ij=tuple(map(int, goal_ij))))
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        ob, info = env.reset(seed=seed, options=options)
    finally:
        np.random.set_state(state)
    return ob, info


def start_episode(world, query: Query, seed: int, max_steps: int, noisy: bool = False):
    """A fresh env of `world` (anything with OGBench's maze `make_env`: the point, its frames, the ant)
    reset to `query` (`reset_to`) and, by the paper's protocol unless `noisy`, set on the start cell's
    centre: (env, observation, the reset's info)."""
    env = world.make_env(max_episode_steps=max_steps, add_noise_to_goal=noisy)
    ob, info = reset_to(env, query, seed)
    if not noisy:
        env.unwrapped.set_xy(np.asarray(query.start_xy))
        ob = env.unwrapped.get_ob()
    return env, ob, info


class MazePositions:
    """What a maze episode perceives, from its `path` of positions, `start_xy` and `goal_xy` (the point's
    and the ant's episodes)."""

    path: list[np.ndarray]
    start_xy: np.ndarray
    goal_xy: np.ndarray

    @property
    def xy(self) -> np.ndarray:
        return self.path[-1].copy()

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


class MazeEpisode(MazePositions, Episode):
    """A running PointMaze episode; its states are the agent's positions (`path`)."""

    def __init__(self, world: World, query: Query, *, max_steps: int = MAX_EPISODE_STEPS,
                 noisy: bool = False, seed: int = 0):
        self.world = world
        self.query = query
        self.max_steps = max_steps
        self.env, ob, _ = start_episode(world, query, seed, max_steps, noisy)
        self.start_xy = np.array(ob[:2], dtype=np.float64)
        self.goal_xy = np.array(self.env.unwrapped.cur_goal_xy, dtype=np.float64)
        self.path: list[np.ndarray] = [self.start_xy.copy()]
        self.plans: list[np.ndarray] = []

    def track(self, plan: np.ndarray) -> "PositionTracking":
        return PositionTracking(self, WaypointTracker(plan))


class PositionTracking:
    """The waypoint tracker toward the plan's positions; done when the plan's end is reached."""

    limit = None

    def __init__(self, episode: MazeEpisode, tracker: WaypointTracker):
        self.episode, self.tracker = episode, tracker

    def action(self) -> np.ndarray:
        self.xy = self.episode.path[-1]
        return self.tracker.act(self.xy)

    def observe(self, ob: np.ndarray, terminated: bool) -> bool:
        new = np.array(ob[:2], dtype=np.float64)
        self.episode.path.append(new)
        return self.tracker.finished(new, float(np.abs(new - self.xy).max()))
