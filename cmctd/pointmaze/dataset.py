"""Offline PointMaze *stitch* datasets, generated in the real env (OGBench's download is unreachable).

The protocol reproduces OGBench's stitch generator: each episode starts in a uniformly drawn free cell
(centre + uniform noise of +-1.0 per axis), its goal is a cell exactly 4 BFS steps away (the start if
there is none), and the expert acts with the unit vector toward the next BFS cell's centre plus
N(0, 0.5^2) noise, clipped to [-1, 1], for 201 steps with `terminate_at_goal=False`. Files use OGBench's
`.npz` layout (observations, actions, terminals, qpos, qvel; `-val.npz` beside), so
`ogbench.make_env_and_datasets(name, dataset_path=...)` loads them. A `cmctd_world` entry records the
world (maze or cube env; older files: `cmctd_maze`); OGBench ignores it. The file functions here serve
every world's datasets (`cmctd.cube.data` makes the cube ones).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from cmctd.errors import UserError
from cmctd.pointmaze.world import World
from cmctd.artifacts import val_path
from cmctd.planning import dataset_file
from cmctd.planning.dataset_file import save_dataset
from cmctd.planning.family import DatasetRequest, Progress
from cmctd.planning.transitions import Transitions

EPISODE_STEPS = 201
TRAIN_EPISODES = 5000
VAL_EPISODES = 500
HOP_CELLS = 4
ACTION_NOISE = 0.5
START_NOISE = 1.0


def dataset_name(maze: str) -> str:
    return f"pointmaze-{maze}-stitch-v0"


def default_dataset_path(maze: str) -> Path:
    return dataset_file.default_path(dataset_name(maze))


def next_cell_tables(world: World) -> dict[tuple[int, int], np.ndarray]:
    """For every goal cell, the BFS next cell from every cell: [rows, cols, 2]."""
    g = world.geometry
    tables = {}
    for goal in map(tuple, g.free_cells):
        table = np.zeros(g.shape + (2,), dtype=np.int64)
        for cell in map(tuple, g.free_cells):
            table[cell] = g.next_cell(cell, goal)
        tables[goal] = table
    return tables


def expert_action(world: World, table: np.ndarray, goal, xy: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """OGBench's noisy PointMaze expert: the unit vector toward the next BFS cell's centre on the way to
    `goal` (`table`: its `next_cell_tables` entry) plus N(0, ACTION_NOISE^2), clipped to [-1, 1]."""
    g = world.geometry
    cell = tuple(g.xy_to_ij(xy))
    sub = g.ij_to_xy(table[cell]) if g.is_free_cell(cell) else g.ij_to_xy(goal)
    d = sub - xy
    return np.clip(d / (np.linalg.norm(d) + 1e-6) + rng.normal(0.0, ACTION_NOISE, 2), -1.0, 1.0)


def generate_stitch(world: World, episodes: int, seed: int,
                    progress: Callable[[int], None] | None = None) -> dict[str, np.ndarray]:
    """`episodes` stitch episodes of `EPISODE_STEPS` steps each, deterministic in `seed`."""
    g = world.geometry
    rng = np.random.default_rng(seed)
    tables = next_cell_tables(world)
    env = world.make_env(terminate_at_goal=False, max_episode_steps=EPISODE_STEPS)
    u = env.unwrapped
    record = Transitions(episodes * EPISODE_STEPS)
    goals = np.zeros((episodes, 2), np.int16)
    free = g.free_cells
    for ep in range(episodes):
        start = tuple(free[rng.integers(len(free))])
        hops = np.argwhere(g.bfs(start) == HOP_CELLS)
        goal = tuple(hops[rng.integers(len(hops))]) if len(hops) else start
        ob, _ = env.reset(seed=seed * 1_000_003 + ep,
                          options=dict(task_info=dict(init_ij=start, goal_ij=goal)))
        u.set_xy(g.ij_to_xy(start) + rng.uniform(-START_NOISE, START_NOISE, 2))
        ob = u.get_ob()
        goals[ep] = goal
        table = tables[goal]
        for t in range(EPISODE_STEPS):
            xy = ob[:2]
            action = expert_action(world, table, goal, xy, rng)
            ob, _, terminated, truncated, info = env.step(action)
            record.add(xy, action, terminated or truncated, info)
        if progress is not None:
            progress(ep + 1)
    env.close()
    return {**record.arrays(), "cmctd_goal_ij": goals}


def check_positions(world: World, data: dict[str, np.ndarray], path: Path) -> None:
    """A dataset of another maze (without a world record) shows up as positions in walls."""
    obs = data["observations"]
    sample = obs[:: max(1, len(obs) // 20000)]
    inside = world.geometry.wall_clearance(sample) > 0
    if inside.mean() < 0.99:
        raise UserError(f"dataset file {path} does not fit the {world.name} maze "
                        f"({100 * (1 - inside.mean()):.1f}% of positions are in walls)")


def episodes_of(data: dict[str, np.ndarray]) -> np.ndarray:
    """Observations regrouped per episode: [E, steps, 2] (every episode has the same length)."""
    ends = np.flatnonzero(data["terminals"])
    length = int(ends[0]) + 1
    if len(data["terminals"]) % length or not np.array_equal(ends + 1, np.arange(1, len(ends) + 1) * length):
        raise UserError("dataset episodes do not all have the same length")
    return data["observations"].reshape(-1, length, 2)


def make_stitch(world: World, train: Path, request: DatasetRequest, progress: Progress) -> str:
    """The training split into `train` and the validation split beside it, each from its own seed of the
    generator (`2 seed`, `2 seed + 1`); returns what was made."""
    episodes = request.episodes or TRAIN_EPISODES
    val_episodes = request.val_episodes or VAL_EPISODES
    for path, n, seed in ((train, episodes, 2 * request.seed), (val_path(train), val_episodes, 2 * request.seed + 1)):
        data = generate_stitch(world, n, seed, progress=progress(f"{world.name} {path.name}", n))
        save_dataset(path, data, world.name)
    return f"{episodes} + {val_episodes} episodes"


def dataset_stats(world: World, data: dict[str, np.ndarray]) -> dict[str, float]:
    """The statistics that show a dataset follows the stitch protocol."""
    g = world.geometry
    obs = episodes_of(data)
    acts = data["actions"].reshape(obs.shape)
    starts = g.xy_to_ij(obs[:, 0])
    ends = g.xy_to_ij(obs[:, -1])
    moved = (obs[:, 1:] - obs[:, :-1]) / 0.2
    stats = {
        "episodes": len(obs),
        "episode_length": obs.shape[1],
        "transitions": len(obs) * (obs.shape[1] - 1),
        "mean_abs_action": float(np.abs(acts).mean()),
        "clipped_fraction": float((np.abs(acts) >= 1.0 - 1e-6).mean()),
        "speed_limit_fraction": float(np.all(np.abs(moved - acts[:, :-1]) < 1e-3, axis=-1).mean()),
        "mean_displacement": float(np.linalg.norm(obs[:, -1] - obs[:, 0], axis=-1).mean()),
        "positions_in_walls": float((g.wall_clearance(obs.reshape(-1, 2)) <= 0).mean()),
    }
    if "cmctd_goal_ij" in data:
        goals = data["cmctd_goal_ij"].astype(np.int64)
        hops = np.array([g.bfs(gl)[tuple(st)] for st, gl in zip(starts, goals)])
        stats["hop_4_fraction"] = float((hops == HOP_CELLS).mean())
        stats["end_at_goal_fraction"] = float(np.all(ends == goals, axis=-1).mean())
    return stats
