"""AntMaze datasets by OGBench's protocol (`data_gen_scripts/generate_locomaze.py`), made in the real env.

- navigate: 1000 episodes of 1001 steps (giant: 500 of 2001); the start is any free cell, the goal a
  cell that is not a straight hallway, and a new such goal is drawn whenever the env reports success.
- stitch: 5000 episodes of 201 steps; the goal is a cell exactly 4 BFS steps from the start (the ant
  stays there once it arrives; episodes do not end at the goal).
- both: the env's start noise (uniform ±1 per axis about the cell centre) and goal noise, the expert
  of `cmctd.antmaze.expert` with N(0, 0.2²) action noise, `terminate_at_goal=False`; validation splits
  of a tenth; OGBench's `.npz` layout (observations [N, 29], actions [N, 8], terminals, qpos [N, 15],
  qvel [N, 14]), so `ogbench.make_env_and_datasets(name, dataset_path=...)` loads them.
Deviation from OGBench's data: the expert is a scripted gait, not OGBench's SAC policy (docs/antmaze.md).
Files record their world as 'antmaze-M-navigate' / 'antmaze-M-stitch' (a navigate file is no planner's
training data); stitch files also hold each episode's goal cell (`cmctd_goal_ij`, ignored by OGBench).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from cmctd.antmaze.expert import ACTION_NOISE, AntExpert
from cmctd.antmaze.world import OBS_DIM, AntWorld, flipped, load_ant_world
from cmctd.errors import UserError
from cmctd.planning import dataset_file
from cmctd.planning.data_parts import episode_seed, generate_parts
from cmctd.planning.transitions import Transitions
from cmctd.pointmaze.episode import reset_cells

KINDS = ("navigate", "stitch")
#: (training episodes, steps per episode) by OGBench's commands; giant navigate is 500 × 2001.
SIZES = {"navigate": (1000, 1001), "stitch": (5000, 201)}
GIANT_NAVIGATE = (500, 2001)
HOP_CELLS = 4
#: Episodes per part file (about 10 s of simulation each here).
CHUNKS = {"navigate": 10, "stitch": 50}


def sizes(world: AntWorld, kind: str) -> tuple[int, int]:
    """(training episodes, steps per episode) of OGBench's `kind` dataset of `world`."""
    return GIANT_NAVIGATE if (kind, world.maze) == ("navigate", "giant") else SIZES[kind]


def record_name(world: AntWorld, kind: str) -> str:
    """What a dataset file records as its world ('antmaze-giant-stitch')."""
    return f"{world.name}-{kind}"


def default_path(world: AntWorld, kind: str) -> Path:
    return dataset_file.default_path(f"{world.name}-{kind}-v0")


def vertex_cells(world: AntWorld) -> np.ndarray:
    """OGBench's navigate goal cells: free cells that are not a straight hallway (free on two opposite
    sides, walled on the other two)."""
    grid = world.world.geometry.grid
    out = []
    for i, j in np.argwhere(grid == 0):
        up, down, left, right = grid[i - 1, j] == 0, grid[i + 1, j] == 0, grid[i, j - 1] == 0, grid[i, j + 1] == 0
        if (up and down and not left and not right) or (left and right and not up and not down):
            continue
        out.append((i, j))
    return np.array(out)


def ant_episodes(world: AntWorld, kind: str, seed: int, split: str, first: int, count: int) -> dict[str, np.ndarray]:
    """Episodes `first` .. `first + count - 1` of a split, stacked along time."""
    maze = world.world
    g = maze.geometry
    free, vertices = g.free_cells, vertex_cells(world)
    _, steps = sizes(world, kind)
    env = world.make_env(terminate_at_goal=False, max_episode_steps=steps)
    u = env.unwrapped
    record = Transitions(count * steps)
    goals = np.zeros((count, 2), np.int16)
    try:
        for e, index in enumerate(range(first, first + count)):
            s = episode_seed(seed, split, index)
            rng = np.random.default_rng(s)
            start = tuple(free[rng.integers(len(free))])
            if kind == "stitch":
                hops = np.argwhere(g.bfs(start) == HOP_CELLS)
                goal = tuple(hops[rng.integers(len(hops))]) if len(hops) else start
            else:
                goal = tuple(vertices[rng.integers(len(vertices))])
            ob, _ = reset_cells(env, start, goal, s)
            goals[e] = goal
            expert = AntExpert(maze, goal, ACTION_NOISE, rng)
            for t in range(steps):
                action = expert.act(ob)
                next_ob, _, _, _, info = env.step(action)
                record.add(ob, action, t == steps - 1, info)
                if kind == "navigate" and info["success"]:          # a new goal, as OGBench's navigate data
                    goal = tuple(vertices[rng.integers(len(vertices))])
                    u.set_goal(goal_ij=goal)
                    expert.goal_ij = goal
                ob = next_ob
    finally:
        env.close()
    return {**record.arrays(), "cmctd_goal_ij": goals}


def _navigate_chunk(name: str, seed: int, split: str, first: int, count: int) -> dict[str, np.ndarray]:
    return ant_episodes(load_ant_world(name.removesuffix("-navigate")), "navigate", seed, split, first, count)


def _stitch_chunk(name: str, seed: int, split: str, first: int, count: int) -> dict[str, np.ndarray]:
    return ant_episodes(load_ant_world(name.removesuffix("-stitch")), "stitch", seed, split, first, count)


CHUNK_MAKERS = {"navigate": _navigate_chunk, "stitch": _stitch_chunk}


def generate_ant(world: AntWorld, kind: str, train: Path, episodes: int, val_episodes: int, seed: int, workers: int,
                 progress: Callable[[int], None] | None = None) -> None:
    """Write `train` and its `-val.npz` with `workers` processes, resumable (`cmctd.planning.data_parts`)."""
    generate_parts(record_name(world, kind), CHUNK_MAKERS[kind], train, episodes, val_episodes, seed, workers,
                   CHUNKS[kind], progress)


def load_ant(path: Path, world: AntWorld, kind: str) -> dict[str, np.ndarray]:
    """One split of `world`'s `kind` dataset, checked (OGBench's fields, the world it records, whole
    episodes of the protocol's length)."""
    data = dataset_file.load_dataset(path, record_name(world, kind))
    _, steps = sizes(world, kind)
    obs = data["observations"]
    if obs.ndim != 2 or obs.shape[1] != OBS_DIM or len(obs) % steps or not len(obs):
        raise UserError(f"dataset file {path} does not hold whole {steps}-step ant episodes of {OBS_DIM}-number "
                        f"observations; regenerate it with `cmctd-cluster dataset --env {world.name}-{kind}-v0`")
    return data


def episodes(data: dict[str, np.ndarray], key: str, steps: int) -> np.ndarray:
    """One field regrouped per episode: [E, steps, ...]."""
    return data[key].reshape((-1, steps) + data[key].shape[1:])


def plan_episodes(world: AntWorld, kind: str, path: Path) -> np.ndarray:
    """The planned states of one split's episodes, [E, steps, 2]: the ant's xy (what the diffusion
    planner is trained on and the data knowledge is estimated from)."""
    data = load_ant(path, world, kind)
    return episodes(data, "observations", sizes(world, kind)[1])[..., :2].astype(np.float32)


def controller_episodes(world: AntWorld, splits: list[dict[str, np.ndarray]], kinds: list[str],
                        length: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """The controller's training episodes from dataset splits of the given kinds: observations [E, length,
    29] and actions [E, length, 8], every episode cut into `length`-step pieces (a stitch episode loses
    its last step, a navigate one one step in 1001), so navigate and stitch data stack into one set."""
    obs, acts = [], []
    for data, kind in zip(splits, kinds):
        steps = sizes(world, kind)[1]
        n = (steps // length) * length
        for key, out in (("observations", obs), ("actions", acts)):
            e = episodes(data, key, steps)[:, :n]
            out.append(e.reshape((-1, length) + e.shape[2:]))
    return np.concatenate(obs), np.concatenate(acts)


def ant_stats(world: AntWorld, kind: str, data: dict[str, np.ndarray]) -> dict:
    """The statistics that compare a dataset with OGBench's (torso height, speed, action spread) and show
    it follows the protocol (stitch: the share of episodes that end in their goal cell)."""
    g = world.world.geometry
    _, steps = sizes(world, kind)
    obs = episodes(data, "observations", steps).astype(np.float64)
    speed = np.linalg.norm(np.diff(obs[..., :2], axis=1), axis=-1) / 0.1
    stats = {
        "episodes": int(len(obs)), "episode_length": steps, "transitions": int(obs.shape[0] * obs.shape[1]),
        "torso_height_mean": float(obs[..., 2].mean()), "torso_height_std": float(obs[..., 2].std()),
        "xy_speed_mean_m_s": float(speed.mean()),
        "xy_velocity_std": float(obs[..., 15:17].std()),
        "action_std": float(data["actions"].std()),
        "flipped_fraction": float(flipped(obs).any(axis=1).mean()),
        "positions_in_walls": float((g.wall_clearance(obs[..., :2].reshape(-1, 2)) <= 0).mean()),
        "free_cells_visited_fraction": float(len({tuple(c) for c in g.xy_to_ij(obs[:, ::10, :2].reshape(-1, 2))}
                                                 & {tuple(c) for c in g.free_cells}) / len(g.free_cells)),
    }
    # 100-step stretches spent in one cell: the expert circling a goal cell's centre while the env's
    # (noisy) goal lies more than 0.5 from it, so no success draws the next goal (navigate)
    cut = obs[:, : (steps // 100) * 100, :2].reshape(len(obs), -1, 100, 2)
    ij = g.xy_to_ij(cut)
    stats["one_cell_100_step_fraction"] = float(np.all(ij == ij[:, :, :1], axis=(-1, -2)).mean())
    if kind == "stitch" and "cmctd_goal_ij" in data:
        ends = g.xy_to_ij(obs[:, -1, :2])
        stats["end_in_goal_cell_fraction"] = float(np.all(ends == data["cmctd_goal_ij"], axis=-1).mean())
    return stats
