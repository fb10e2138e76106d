"""Benchmark of the execution shortcut: the same raw plans, shortcut two ways, executed in MuJoCo.

    python benchmarks/shortcut.py [--maze medium,large,giant] [--seeds 2] [--knowledge data|map]

For each maze, task 1-5 and seed, the Preplan Composer (in-process, shipped graph) plans without a
shortcut; its raw stitched plan is then shortcut by straight segments between plan points
(`paths.straight_shortcut`, the earlier rule) and by the corridor rule (`paths.shortcut`), and each is
executed from the same start. Both shortcuts run through the free space of `--knowledge` (the
dataset's estimate by default; `map` is the privileged ablation). Reports mean executed steps / physical
minimum, success, and the median seconds per corridor shortcut.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from cmctd.cluster.composers import RuntimeOptions, make_composer
from cmctd.families import resolve_world
from cmctd.planning.evaluation import run_item
from cmctd.pointmaze.episode import MazeEpisode
from cmctd.pointmaze.paths import shortcut, straight_shortcut
from cmctd.search.knowledge import mode_label
from cmctd.planning.settings import PlannerSettings
from cmctd.pointmaze.world import load_world, task_query


def execute(world, query, seed: int, plan: np.ndarray) -> tuple[int, bool]:
    episode = MazeEpisode(world, query, seed=seed)
    try:
        episode.follow(plan)
        return episode.steps, episode.success
    finally:
        episode.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maze", default="medium,large,giant")
    ap.add_argument("--seeds", type=int, default=2, help="seeds per task (default 2)")
    ap.add_argument("--knowledge", default="data", help="data (default) or map (privileged)")
    ap.add_argument("--out", type=Path, default=Path("runs/bench/shortcut.json"))
    args = ap.parse_args()
    rows = []
    for maze in args.maze.split(","):
        world = load_world(maze)
        settings = PlannerSettings(shortcut=False, knowledge=args.knowledge)
        family, name = resolve_world(f"pointmaze-{maze}")
        setup = family.load(name, settings, {})
        free = setup.knowledge.free
        composer = make_composer("preplan", setup, settings, RuntimeOptions(backend="inprocess"))
        ratios = {"straight": [], "corridor": []}
        success = {"straight": 0, "corridor": 0}
        seconds = []
        for task in range(1, 6):
            query = task_query(world, task)
            for seed in range(args.seeds):
                run = run_item(setup, query, composer, seed)
                result, episode = run.result, run.episode
                raw = episode.plans[0]
                t0 = time.perf_counter()
                corridor_plan = shortcut(free, raw)
                seconds.append(time.perf_counter() - t0)
                for name, plan in (("straight", straight_shortcut(free, raw)), ("corridor", corridor_plan)):
                    steps, ok = execute(world, query, seed, plan)
                    success[name] += ok
                    if ok:
                        ratios[name].append(steps / result.physical_min)
        runs = 5 * args.seeds
        row = {"maze": maze, "knowledge": mode_label(args.knowledge), "runs": runs,
               **{f"{k}_ratio": round(float(np.mean(v)), 3) for k, v in ratios.items()},
               **{f"{k}_success": success[k] / runs for k in success},
               "corridor_seconds_median": round(statistics.median(seconds), 3)}
        rows.append(row)
        print(row, flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
