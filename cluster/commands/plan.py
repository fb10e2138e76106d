"""`cmctd-cluster plan`: plan one query with a composer, execute it in MuJoCo, write JSON and a PNG."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from cmctd.cluster.commands.options import (add_maze, add_planner_options, add_query, add_runtime_options,
                                            add_visual_options, output_folder, refuse_visual_options,
                                            runtime_from_args, settings_from_args, visual_setup_from_args)
from cmctd.cluster.commands.queries import queries_from_args
from cmctd.cluster.composers import COMPOSER_NAMES, VISUAL_COMPOSER_NAMES, make_composer, make_visual_composer
from cmctd.cube.world import CUBE_ENVS
from cmctd.cube.episode import TASKS, check_tasks
from cmctd.cube.planners import CUBE_PLANNERS, load_cube_setup, make_cube_planner
from cmctd.cube.plotting import save_cube_episode
from cmctd.errors import UserError
from cmctd.planning.evaluation import run_cube_task, run_query
from cmctd.pointmaze.knowledge import mode_label
from cmctd.pointmaze.plotting import save_episode
from cmctd.visual.world import VISUAL_ENVS, is_visual_env
from cmctd.pointmaze.world import load_world



def add_parser(sub) -> None:
    p = sub.add_parser("plan", help="plan one query with a composer and execute it",
                       description="Plan a start/goal query with a composer, execute the plan in the real "
                                   "MuJoCo env, print a summary, and write plan.json and plan.png.")
    add_maze(p, required=False)
    p.add_argument("--env", default=None, metavar="{" + ",".join(CUBE_ENVS + VISUAL_ENVS) + "}",
                   help="cube manipulation env instead of a maze (composers: " + ", ".join(CUBE_PLANNERS)
                        + "), or a visual maze env (composers: " + ", ".join(VISUAL_COMPOSER_NAMES) + ")")
    add_visual_options(p)
    add_query(p, many=False)
    p.add_argument("--composer", default=None,
                   help=f"one of: {', '.join(COMPOSER_NAMES)} (default distributed; cube envs: "
                        f"{', '.join(CUBE_PLANNERS)}, default online)")
    p.add_argument("--controller", type=Path, default=None,
                   help="cube envs: controller checkpoint (default: the one train-controller wrote, else the shipped one)")
    p.add_argument("--seed", type=int, default=0, help="search seed (default 0)")
    add_planner_options(p)
    add_runtime_options(p)
    p.add_argument("--out", type=Path, default=Path("runs/plan"), help="output folder (default runs/plan)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if (args.maze is None) == (args.env is None):
        raise UserError("name one world: --maze MAZE (PointMaze) or --env ENV (cube manipulation)")
    if args.env is not None and is_visual_env(args.env):
        return run_visual(args)
    refuse_visual_options(args)
    if args.env is not None:
        return run_cube(args)
    args.composer = args.composer or "distributed"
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


def run_cube(args: argparse.Namespace) -> int:
    """`plan --env`: one cube task planned and executed; summary, JSON (plans, executed states) and PNG."""
    if args.start_cell or args.goal_cell:
        raise UserError(f"--start-cell/--goal-cell are for PointMaze; cube envs run OGBench's tasks 1-{TASKS} (--task)")
    task = check_tasks([args.task or 1])[0]
    out = output_folder(args.out)
    settings = settings_from_args(args)
    setup = load_cube_setup(args.env, args.checkpoint, args.controller, hold=settings.hold)
    planner = make_cube_planner(args.composer or "online", setup, settings)
    run = run_cube_task(setup.world, task, planner, setup.controller, args.seed)
    result, episode = run.result, run.episode
    name = f"{result.maze}-{result.planner}-{result.query}-s{args.seed}"
    record = {**result.to_json(), "knowledge_detail": setup.knowledge.describe(),
              "plan": [p.tolist() for p in episode.plans], "executed": np.asarray(episode.states).tolist()}
    (out / f"{name}.json").write_text(json.dumps(record))
    save_cube_episode(out / f"{name}.png", episode, f"{name}: {'success' if result.success else 'failure'}, "
                      f"{result.steps} steps")
    print(f"{result.maze} {result.query} {result.planner} [knowledge {setup.knowledge.label}]: "
          f"{'SUCCESS' if result.success else 'FAILURE'}; executed {result.steps} of {episode.max_steps} steps; "
          f"planning {result.planning_time:.2f} s")
    if result.stats:
        print("search: " + ", ".join(f"{k}={v}" for k, v in result.stats.items()))
    print(f"wrote {out / (name + '.json')} and {name}.png")
    return 0 if result.success else 1


def run_visual(args: argparse.Namespace) -> int:
    """`plan --env visual-pointmaze-*`: one query planned from frames and executed; summary, JSON, PNG."""
    from cmctd.planning.evaluation import run_visual_query
    from cmctd.visual.plotting import save_visual_episode

    settings = settings_from_args(args)
    setup = visual_setup_from_args(args, settings)
    out = output_folder(args.out)
    tasks = [args.task] if args.task is not None else (None if args.start_cell else [1])
    query = queries_from_args(setup.world.world, tasks, args.start_cell, args.goal_cell)[0]
    planner = make_visual_composer(args.composer or "online", setup, settings, runtime_from_args(args), args.threads)
    try:
        planner.prepare()
        run = run_visual_query(setup.world, query, planner, setup.vision, args.seed, full_speed=not args.learned_speed)
        extra = planner.runtime_summary()
    finally:
        planner.close()
    result, episode = run.result, run.episode
    name = f"{result.maze}-{result.planner}-{result.query}-s{args.seed}"
    record = {**result.to_json(), **extra, "knowledge_detail": setup.knowledge.describe(),
              "planner_checkpoint": setup.model.content_hash, "vision_checkpoint": setup.vision.content_hash,
              "plan": [p.tolist() for p in episode.plans], "executed": np.asarray(episode.path).tolist(),
              "executed_estimated": np.asarray(episode.states)[:, :2].tolist()}
    (out / f"{name}.json").write_text(json.dumps(record))
    save_visual_episode(out / f"{name}.png", episode, f"{name}: {'success' if result.success else 'failure'}, "
                        f"{result.steps} steps", free=setup.knowledge.positions.free, trace=run.trace)
    ratio = f"{result.steps_ratio:.2f}x" if result.steps_ratio else "-"
    print(f"{result.maze} {result.query} {result.planner} [knowledge {setup.knowledge.label}]: "
          f"{'SUCCESS' if result.success else 'FAILURE'}; executed {result.steps} steps (physical minimum "
          f"{result.physical_min}, {ratio}); planning {result.planning_time:.2f} s")
    if result.stats:
        print("search: " + ", ".join(f"{k}={v}" for k, v in result.stats.items()))
    print(f"wrote {out / (name + '.json')} and {name}.png")
    return 0 if result.success else 1
