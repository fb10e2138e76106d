"""Whether two installs simulate alike: the same seeded random actions from the same OGBench reset,
the observation after 1, 10, 50 and 200 steps, as JSON. Run it in each install and compare with
`--against` (the largest absolute difference per world and step).

    python benchmarks/physics_check.py --out a.json              # in one install
    python benchmarks/physics_check.py --against a.json          # in the other

Why: every result of this project was measured with the MuJoCo that `pyproject.toml` pins; a newer
MuJoCo starts the cube worlds from the same state and departs from it at the first step
(docs/results.md#the-simulators-version).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from cmctd.artifacts import versions
from cmctd.envs import make_env

WORLDS = ("cube-double-v0", "pointmaze-medium-v0", "antmaze-medium-v0")
STEPS = (1, 10, 50, 200)


def trajectory(env_id: str, seed: int = 0) -> dict[str, list[float]]:
    """The observation at reset and after each of `STEPS` steps of seeded uniform actions."""
    env = make_env(env_id, disable_env_checker=True)
    try:
        np.random.seed(seed)                  # OGBench's mazes draw their reset noise from numpy's global rng
        ob, _ = env.reset(seed=seed, options=dict(task_id=1))
        rows = {"reset": np.asarray(ob, dtype=np.float64).tolist()}
        rng = np.random.default_rng(seed)
        for t in range(1, max(STEPS) + 1):
            ob, *_ = env.step(rng.uniform(-1.0, 1.0, env.action_space.shape))
            if t in STEPS:
                rows[str(t)] = np.asarray(ob, dtype=np.float64).tolist()
        return rows
    finally:
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=None, help="write this install's trajectories here")
    parser.add_argument("--against", type=Path, default=None, help="compare with another install's --out")
    args = parser.parse_args()
    here = {"versions": versions(), **{w: trajectory(w) for w in WORLDS}}
    if args.out is not None:
        args.out.write_text(json.dumps(here))
        print(f"wrote {args.out}")
    if args.against is not None:
        there = json.loads(args.against.read_text())
        print(f"mujoco {here['versions']['mujoco']} against {there['versions']['mujoco']}: largest |difference| "
              "of the observation")
        for w in WORLDS:
            diffs = {k: float(np.max(np.abs(np.array(here[w][k]) - np.array(there[w][k])))) for k in here[w]}
            print(f"  {w:22s} " + "  ".join(f"{k}: {v:.2e}" for k, v in diffs.items()))


if __name__ == "__main__":
    main()
