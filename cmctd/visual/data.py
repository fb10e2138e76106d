"""Offline Visual PointMaze datasets: *navigate*-style 1000-step trajectories observed as 64×64 frames.

The paper (appendix C, visual maze) uses OGBench's data generation for 1000-step trajectories on the
medium and large maps. Here: each episode starts in a uniformly drawn free cell (centre + uniform
noise of ±1.0 per axis) with a uniformly drawn goal cell; the noisy expert of the stitch data
(`cmctd.pointmaze.dataset.expert_action`: toward the next BFS cell, N(0, 0.5²) noise) walks there, and whenever
the agent is within the env's success radius of the goal a new goal cell is drawn; 1000 steps,
`terminate_at_goal=False`. The generator reads the simulator (the expert needs the map and the true
position); the planner never sees any of it but the frames. Files use OGBench's `.npz` layout:
`observations` are the uint8 frames [N, 64, 64, 3], `qpos` / `qvel` the true position and velocity
(the position estimator's training labels and the evaluator's), `actions`, `terminals`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from cmctd.planning.data_parts import episode_seed, generate_parts
from cmctd.planning import dataset_file
from cmctd.planning.dataset_file import load_dataset
from cmctd.planning.transitions import Transitions
from cmctd.pointmaze.dataset import START_NOISE, expert_action, next_cell_tables
from cmctd.errors import UserError
from cmctd.visual.world import FRAME, RENDERING, VisualWorld, load_visual_world

EPISODE_STEPS = 1000
#: Episodes per part file (~25 s of rendering here).
CHUNK = 5
#: Default sizes: OGBench's visual navigate sets hold 1000 episodes of 1000 steps; rendering runs ~215
#: frames/s per core here, so 200 + 20 episodes (220 000 frames) take ~9 min on 2 cores (docs/visual.md).
TRAIN_EPISODES = 200
VAL_EPISODES = 20


def default_path(world: VisualWorld) -> Path:
    return dataset_file.default_path(world.dataset_name)


def load_visual(path: Path, world: VisualWorld) -> dict[str, np.ndarray]:
    """One split of `world`'s frames, checked (`cmctd.planning.dataset_file.load_dataset`, and frames of the right size)."""
    data = load_dataset(path, world.name, extra=())
    obs = data["observations"]
    if obs.shape[1:] != FRAME or obs.dtype != np.uint8:
        raise UserError(f"dataset file {path} holds {obs.dtype} observations of shape {obs.shape[1:]}, not "
                        f"{FRAME[0]}×{FRAME[1]} RGB frames; it is not a {world.name} dataset")
    if len(obs) % EPISODE_STEPS:
        raise UserError(f"dataset file {path} does not hold whole {EPISODE_STEPS}-step episodes; regenerate it")
    return data


def navigate_episodes(world: VisualWorld, seed: int, split: str, first: int, count: int) -> dict[str, np.ndarray]:
    """Episodes `first` .. `first + count - 1` of a split, stacked along time."""
    maze = world.world
    g = maze.geometry
    tables = next_cell_tables(maze)
    free = g.free_cells
    env = world.make_env(terminate_at_goal=False, max_episode_steps=EPISODE_STEPS)
    u = env.unwrapped
    record = Transitions(count * EPISODE_STEPS)
    try:
        for index in range(first, first + count):
            s = episode_seed(seed, split, index)
            rng = np.random.default_rng(s)
            start, goal = (tuple(free[i]) for i in rng.choice(len(free), 2, replace=False))
            env.reset(seed=s, options=dict(task_info=dict(init_ij=start, goal_ij=goal)))
            u.set_xy(g.ij_to_xy(start) + rng.uniform(-START_NOISE, START_NOISE, 2))
            ob = u.get_ob()
            for t in range(EPISODE_STEPS):
                xy = u.get_xy()
                if np.linalg.norm(xy - g.ij_to_xy(goal)) <= maze.goal_tolerance:      # reached: a new goal
                    here = tuple(g.xy_to_ij(xy))
                    goal = here
                    while goal == here:
                        goal = tuple(free[rng.integers(len(free))])
                action = expert_action(maze, tables[goal], goal, xy, rng)
                next_ob, _, _, _, info = env.step(action)
                record.add(ob, action, t == EPISODE_STEPS - 1, info)
                ob = next_ob
    finally:
        env.close()
    return record.arrays()


def _navigate_chunk(name: str, seed: int, split: str, first: int, count: int) -> dict[str, np.ndarray]:
    return navigate_episodes(load_visual_world(name), seed, split, first, count)


def generate_visual(world: VisualWorld, train: Path, episodes: int, val_episodes: int, seed: int, workers: int,
                    progress: Callable[[int], None] | None = None) -> None:
    """Write `train` and its `-val.npz` with `workers` processes, resumable (`cmctd.planning.data_parts`)."""
    generate_parts(world.name, _navigate_chunk, train, episodes, val_episodes, seed, workers, CHUNK, progress)


def visual_stats(world: VisualWorld, data: dict[str, np.ndarray]) -> dict:
    """What shows a dataset follows the protocol: shape, action use, how much of the maze it covers."""
    maze = world.world
    g = maze.geometry
    xy = data["qpos"].astype(np.float64)
    visited = {tuple(c) for c in g.xy_to_ij(xy[:: 10])}
    free = {tuple(c) for c in g.free_cells}
    steps = np.linalg.norm(np.diff(xy.reshape(-1, EPISODE_STEPS, 2), axis=1), axis=-1)
    return {
        "episodes": int(len(xy) // EPISODE_STEPS),
        "episode_length": EPISODE_STEPS,
        "frames": int(len(xy)),
        "frame_shape": list(data["observations"].shape[1:]),
        "rendering": RENDERING,
        "mean_abs_action": float(np.abs(data["actions"]).mean()),
        "mean_speed": float(steps.mean()),
        "free_cells_visited_fraction": float(len(visited & free) / len(free)),
        "positions_in_walls": float((g.wall_clearance(xy) <= 0).mean()),
    }
