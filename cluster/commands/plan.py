"""`cmctd-cluster plan`: plan one query with a composer, execute it in MuJoCo, write JSON and a PNG."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cmctd.cluster.commands.options import (add_maze, add_planner_options, add_query, add_runtime_options,
                                      output_folder, runtime_from_args, settings_from_args)
from cmctd.cluster.commands.queries import queries_from_args
from cmctd.cluster.composers import COMPOSER_NAMES, make_composer
from cmctd.evaluation import run_query
from cmctd.knowledge import mode_label
from cmctd.plotting import save_episode
from cmctd.worlds import load_world



def add_parser(sub) -> None:
    p = sub.add_parser("plan", help="plan one query with a composer and execute it",
                       description="Plan a start/goal query with a composer, execute the plan in the real "
                                   "MuJoCo env, print a summary, and write plan.json and plan.png.")
    add_maze(p)
    add_query(p, many=False)
    p.add_argument("--composer", default="distributed",
                   help=f"one of: {', '.join(COMPOSER_NAMES)} (default distributed)")
    p.add_argument("--seed", type=int, default=0, help="search seed (default 0)")
    add_planner_options(p)
    add_runtime_options(p)
    p.add_argument("--out", type=Path, default=Path("runs/plan"), help="output folder (default runs/plan)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    world = load_world(args.maze)
    out = output_folder(args.out)
    tasks = [args.task] if args.task is not None else None
    if tasks is None and args.start_cell is None:
        tasks = [1]
    query = queries_from_args(world, tasks, args.start_cell, args.goal_cell)[0]
    planner = make_composer(args.composer, world.name, settings_from_args(args), runtime_from_args(args),
                            args.threads)
    try:
        planner.prepare()
        run = run_query(world, query, planner, args.seed)
        result, episode = run.result, run.episode
        extra = planner.runtime_summary()
    finally:
        planner.close()
    name = f"{world.name}-{planner.name}-{query.label}-s{args.seed}"
    knowledge = planner.knowledge.describe() if planner.knowledge is not None else {"mode": "oracle",
                                                                                    "label": mode_label("oracle")}
    record = {**result.to_json(), **extra, "knowledge_detail": knowledge, "plan": [p.tolist() for p in episode.plans],
              "executed": [list(map(float, xy)) for xy in episode.path]}
    (out / f"{name}.json").write_text(json.dumps(record))
    save_episode(out / f"{name}.png", episode, f"{name}: {'success' if result.success else 'failure'}, "
                 f"{result.steps} steps\nknowledge {knowledge['label']}",
                 free=planner.knowledge.free if planner.knowledge is not None else None, trace=run.trace)
    ratio = f"{result.steps_ratio:.2f}x" if result.steps_ratio else "-"
    print(f"{world.name} {query.label} {planner.name} [knowledge {knowledge['label']}]: "
          f"{'SUCCESS' if result.success else 'FAILURE'}; "
          f"executed {result.steps} steps (physical minimum {result.physical_min}, {ratio}); "
          f"planning {result.planning_time:.2f} s")
    if result.stats:
        print("search: " + ", ".join(f"{k}={v}" for k, v in result.stats.items() if k != "path"))
    if "runtime" in extra:
        print(f"runtime: {extra['runtime']}")
    for i, s in enumerate(extra.get("model_servers", [])):
        read = result.stats.get("samples")
        print(f"model server {i}: {s['forward_passes']} forward passes, {s['samples']} samples (rows; mean "
              f"{s['mean_batch']} per pass), busy {s['busy_s']} s"
              + (f", mean queue wait {s['mean_wait_ms']} ms" if "mean_wait_ms" in s else "")
              + (f"; the search read {read} of them (the rest: rounds computed ahead, never read)"
                 if read is not None and len(extra["model_servers"]) == 1 else ""))
    print(f"wrote {out / (name + '.json')} and {name}.png")
    return 0 if result.success else 1
