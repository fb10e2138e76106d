"""Offline cube *play* datasets, generated in the real env with OGBench's scripted plan oracle.

OGBench's download is unreachable here, so the project makes its own, following OGBench's public play
protocol (its `generate_manipspace.py`, `--dataset_type=play`): the env made with
`terminate_at_goal=False, mode='data_collection', max_episode_steps=1001`; OGBench's `CubePlanOracle`
with noise 0.1 and noise smoothing 0.5 acts; whenever it finishes a sub-task the env draws a new target
(`set_new_target(p_stack=...)`), with the episode's stacking probability drawn uniformly from
`cmctd.cube.world.STACK_PROBABILITY` by cube count; actions clipped to [-1, 1]; every 1001-step episode
recorded whole. Files use OGBench's `.npz` layout (observations, actions, terminals, qpos, qvel;
`-val.npz` beside) and load with `ogbench.make_env_and_datasets(..., dataset_path=...)`.

Episodes are made in parallel, resumable chunks (`cmctd.planning.data_parts`), each seeded from (seed, split,
index) alone.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from cmctd.cube.world import STACK_PROBABILITY, CubeWorld, load_cube_world, quiet_reset
from cmctd.planning.data_parts import episode_seed, generate_parts
from cmctd.planning import dataset_file
from cmctd.planning.dataset_file import load_dataset
from cmctd.planning.transitions import Transitions
from cmctd.errors import UserError
from cmctd.cube.reward import implausible

EPISODE_STEPS = 1001
#: Play data by default: OGBench's play sets hold 1000 (single, double), 3000 (triple) and 5000 (quadruple)
#: episodes; here fewer, sized by what 2 cores make in reasonable time (docs/cube.md).
PLAY_EPISODES = {"cube-single": 300, "cube-double": 500, "cube-triple": 1000, "cube-quadruple": 1000}
ORACLE_NOISE = 0.1
ORACLE_SMOOTHING = 0.5
#: Episodes per part file (one unit of work for a process; ~30 s of stepping here).
CHUNK = 10


def default_path(world: CubeWorld) -> Path:
    return dataset_file.default_path(world.dataset_name)


def load_play(path: Path, world: CubeWorld) -> dict[str, np.ndarray]:
    """One split of `world`'s play data, checked (`cmctd.planning.dataset_file.load_dataset`, and observations of the
    world's size)."""
    data = load_dataset(path, world.name, extra=())
    if data["observations"].shape[1:] != (world.obs_dim,):
        raise UserError(f"dataset file {path} has {data['observations'].shape[1:]} observations; "
                        f"{world.name} has {world.obs_dim}")
    return data


def episodes(data: dict[str, np.ndarray], key: str) -> np.ndarray:
    """A field of a loaded play split [E * EPISODE_STEPS, ...] as episodes [E, EPISODE_STEPS, ...]."""
    return data[key].reshape(-1, EPISODE_STEPS, *data[key].shape[1:])


def play_episodes(world: CubeWorld, seed: int, split: str, first: int, count: int) -> dict[str, np.ndarray]:
    """Episodes `first` .. `first + count - 1` of a split, stacked along time."""
    from ogbench.manipspace.oracles.plan.cube_plan import CubePlanOracle

    env = world.make_env(terminate_at_goal=False, mode="data_collection", max_episode_steps=EPISODE_STEPS)
    oracle = CubePlanOracle(env=env, noise=ORACLE_NOISE, noise_smoothing=ORACLE_SMOOTHING)
    saved = np.random.get_state()          # the oracle draws from numpy's global generator
    record = Transitions(count * EPISODE_STEPS)
    try:
        for index in range(first, first + count):
            s = episode_seed(seed, split, index)
            np.random.seed(s)
            ob, info = quiet_reset(env, seed=s)
            p_stack = np.random.uniform(*STACK_PROBABILITY[world.cubes])
            oracle.reset(ob, info)
            done = False
            steps = 0
            while not done:
                action = np.clip(np.asarray(oracle.select_action(ob, info)), -1.0, 1.0)
                next_ob, _, terminated, truncated, info = env.step(action)
                done = terminated or truncated
                steps += 1
                if steps > EPISODE_STEPS:
                    break
                record.add(ob, action, done, info)
                if oracle.done:                       # the sub-task is over: a new target
                    target_ob, target_info = env.unwrapped.set_new_target(p_stack=p_stack)
                    oracle.reset(target_ob, target_info)
                ob = next_ob
            if steps != EPISODE_STEPS:
                raise RuntimeError(f"episode {index} ended after {steps} steps, not {EPISODE_STEPS}")
    finally:
        np.random.set_state(saved)
        env.close()
    return record.arrays()


def _play_chunk(name: str, seed: int, split: str, first: int, count: int) -> dict[str, np.ndarray]:
    return play_episodes(load_cube_world(name), seed, split, first, count)


def generate_play(world: CubeWorld, train: Path, episodes: int, val_episodes: int, seed: int, workers: int,
                  progress: Callable[[int], None] | None = None) -> None:
    """Write `train` and its `-val.npz` (`episodes` and `val_episodes` episodes) with `workers` processes,
    reusing finished part files of an earlier interrupted run with the same settings."""
    generate_parts(world.name, _play_chunk, train, episodes, val_episodes, seed, workers, CHUNK, progress)


#: Windows the plausibility statistic judges: a 200-step plan's length, every 100 steps.
JUDGE_WINDOW, JUDGE_STRIDE = 200, 100


def play_stats(world: CubeWorld, data: dict[str, np.ndarray]) -> dict[str, float]:
    """What shows a play dataset follows the protocol: episode shape, action use, how much the cubes
    move, how often one is lifted or stacked (from the observations; qpos agrees); and how often the cube
    reward (`cmctd.cube.reward`) would call a stretch of this real, physical data implausible, per test
    (its thresholds' false alarms: ideally 0)."""
    obs = data["observations"]
    ends = np.flatnonzero(data["terminals"])
    cubes = world.cube_positions(obs)                                    # [N, cubes, 3]
    moving = np.linalg.norm(np.diff(cubes, axis=0), axis=-1) > 1e-3      # [N - 1, cubes]
    boundary = np.zeros(len(obs) - 1, bool)
    boundary[ends[:-1]] = True                                            # no motion across episodes
    moving[boundary] = False
    lifted = cubes[..., 2] > 0.04
    xy = cubes[..., :2]
    stacked = np.zeros(len(obs), bool)
    for i in range(world.cubes):
        for j in range(world.cubes):
            if i != j:
                stacked |= (np.linalg.norm(xy[:, i] - xy[:, j], axis=-1) < 0.02) & (cubes[:, i, 2] - cubes[:, j, 2] > 0.03)
    lengths = np.diff(np.r_[-1, ends])
    judged = {}
    if len(ends) and np.all(lengths == lengths[0]) and lengths[0] > JUDGE_WINDOW:
        per_episode = cubes.reshape(len(ends), lengths[0], world.cubes, 3)
        effector = world.plan_states(obs)[:, :3].reshape(len(ends), lengths[0], 3)
        starts = range(0, lengths[0] - JUDGE_WINDOW, JUDGE_STRIDE)
        windows = np.concatenate([per_episode[:, t: t + JUDGE_WINDOW] for t in starts])
        verdicts = implausible(windows, effector=np.concatenate([effector[:, t: t + JUDGE_WINDOW] for t in starts]))
        judged = {f"judged_{k}_pct": float(100 * v.any(axis=1).mean()) for k, v in verdicts.items()}
        judged["judged_windows"] = int(len(windows))
    return {
        "episodes": int(len(ends)),
        "episode_length": float(np.median(lengths)) if len(ends) else 0.0,
        "transitions": int(len(obs) - len(ends)),
        "obs_dim": int(obs.shape[1]),
        "mean_abs_action": float(np.abs(data["actions"]).mean()),
        "clipped_fraction": float((np.abs(data["actions"]) >= 1.0 - 1e-6).mean()),
        "cube_moving_fraction": float(moving.any(axis=1).mean()),
        "several_cubes_moving_fraction": float((moving.sum(axis=1) > 1).mean()),
        "cube_lifted_fraction": float(lifted.any(axis=1).mean()),
        "stacked_fraction": float(stacked.mean()),
        **judged,
    }
