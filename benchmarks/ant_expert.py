"""The ant expert's checks (issue 27, item 2): speed in a commanded direction after a direction change,
and flips over long noisy maze episodes.

    python benchmarks/ant_expert.py [--directions 16] [--episodes 100] [--out runs/bench/ant_expert.json]

Speed: on OGBench's open floor (`online-ant-v0`), for each of `--directions` runs the gait walks 200
steps one random heading, then turns to a held-out random heading; the speed is the displacement along
the new heading over steps 250-400 (after the turn has settled), in m/s. Flips: `--episodes` episodes of
1000 steps in the mazes (medium, large, giant in turn), the navigate protocol's expert (BFS steering,
N(0, 0.2²) action noise, a new goal at each success); a flip is the torso leaving heights 0.2-1.0.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from cmctd.antmaze.data import ant_episodes
from cmctd.antmaze.gait import GAIT
from cmctd.antmaze.world import ANT_ENVS, flipped, load_ant_world


def open_floor_speeds(directions: int, seed: int = 0) -> list[float]:
    import warnings

    import gymnasium
    import ogbench.online_locomotion  # noqa: F401  (registers online-ant-v0)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gymnasium.make("online-ant-v0")
    rng = np.random.default_rng(seed)
    speeds = []
    for k in range(directions):
        ob, _ = env.reset(seed=seed * 1000 + k)
        first, second = rng.uniform(-np.pi, np.pi, 2)
        xy = []
        for t in range(400):
            ob, *_ = env.step(GAIT.action(env.unwrapped.data.qpos.tolist() + env.unwrapped.data.qvel.tolist(),
                                          first if t < 200 else second, t))
            if t >= 250:
                xy.append(np.array(env.unwrapped.data.qpos[:2]))
        d = xy[-1] - xy[0]
        speeds.append(float(d @ np.array([np.cos(second), np.sin(second)]) / (0.1 * (len(xy) - 1))))
    env.close()
    return speeds


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--directions", type=int, default=16)
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--out", type=Path, default=Path("runs/bench/ant_expert.json"))
    args = p.parse_args()
    t0 = time.perf_counter()
    speeds = open_floor_speeds(args.directions)
    flips, steps = 0, 0
    for k in range(args.episodes):
        ant = load_ant_world(ANT_ENVS[k % len(ANT_ENVS)])
        obs = ant_episodes(ant, "navigate", 12345, "train", k, 1)["observations"][:1000]
        flips += int(flipped(obs).any())
        steps += len(obs)
    row = {"directions": args.directions, "speed_mean_m_s": float(np.mean(speeds)), "speed_min_m_s": float(np.min(speeds)),
           "speed_max_m_s": float(np.max(speeds)), "episodes": args.episodes, "episode_steps": 1000,
           "flipped_episodes": flips, "seconds": round(time.perf_counter() - t0, 1)}
    print(json.dumps(row))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(row, indent=1))


if __name__ == "__main__":
    main()
