"""Where the ant controller loses held-out 200-step paths: each failure of the judge's starts by cause.

    python benchmarks/ant_paths.py --env antmaze-giant [--starts 50] [--window 200] [--png DIR]

The judge's draw of held-out navigate states (`cmctd.antmaze.controller.judge_controller`, seed 0), each
tracked by the shipped (or built) controller; per failure: flip (torso out of 0.2-1.0), on the path
(the ant ends within 1 of some point of the data's path, short of its end) or off it; whether the ant
was still walking (its speed over the last 50 steps); how many cells the data's path visits (1: the
expert circling a goal cell). Evaluator side (reads the map for the cell counts and pictures).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from cmctd.antmaze import data as ant_data
from cmctd.antmaze.episode import AntEpisode
from cmctd.antmaze.family import load_ant_controller
from cmctd.antmaze.world import load_ant_world
from cmctd.artifacts import val_path
from cmctd.pointmaze.world import task_query


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="antmaze-giant")
    p.add_argument("--starts", type=int, default=50)
    p.add_argument("--window", type=int, default=200)
    p.add_argument("--png", type=Path, default=None, help="write a picture of each failure here")
    args = p.parse_args()
    ant = load_ant_world(args.env)
    steps = ant_data.sizes(ant, "navigate")[1]
    val = ant_data.load_ant(val_path(ant_data.default_path(ant, "navigate")), ant, "navigate")
    g = ant.world.geometry
    rng = np.random.default_rng(0)                                   # the judge's draw
    ep = AntEpisode(ant, task_query(ant.world, 1), load_ant_controller(ant, None), max_steps=10 ** 9)
    obs, qpos, qvel = val["observations"], val["qpos"], val["qvel"]
    rows, one_cell = [], 0
    for k in range(args.starts):
        e = int(rng.integers(len(obs) // steps))
        t = e * steps + int(rng.integers(0, steps - args.window))
        ep.restore(qpos[t], qvel[t])
        plan = obs[t: t + args.window + 1, :2].astype(np.float64)
        cells = len({tuple(c) for c in g.xy_to_ij(plan)})
        one_cell += cells == 1
        ep.follow(plan)
        path = np.array(ep.path)
        err = float(np.linalg.norm(path[-1] - plan[-1]))
        if err <= ant.world.goal_tolerance:
            continue
        near = np.linalg.norm(plan - path[-1], axis=1)
        cause = "flip" if ep.flipped else ("on path" if near.min() < 1.0 else "off path")
        rows.append({"start": k, "cause": cause, "error": round(err, 2), "off_path": round(float(near.min()), 2),
                     "reached_point": int(near.argmin()), "path_cells": cells,
                     "speed_last_50": round(float(np.linalg.norm(np.diff(path[-50:], axis=0), axis=1).mean()), 3),
                     "torso_z": round(float(ep.ob[2]), 2)})
        print(json.dumps(rows[-1]), flush=True)
        if args.png:
            from cmctd.pointmaze.plotting import save_episode_png

            save_episode_png(args.png / f"{ant.name}-path{k}.png", g, start_xy=plan[0], goal_xy=plan[-1], plans=[plan],
                             executed=path, title=f"{ant.name} held-out path {k}: {cause}")
    ep.close()
    causes = {c: sum(r["cause"] == c for r in rows) for c in ("flip", "on path", "off path")}
    print(json.dumps({"env": ant.name, "starts": args.starts, "window": args.window, "failures": len(rows), **causes,
                      "one_cell_paths": int(one_cell), "one_cell_failures": sum(r["path_cells"] == 1 for r in rows)}))


if __name__ == "__main__":
    main()
