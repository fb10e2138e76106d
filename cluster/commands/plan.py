"""`cmctd-cluster plan`: plan one query or task of any world with a composer, execute it in MuJoCo,
write JSON and a PNG."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cmctd.cluster.commands.options import (add_planner_options, add_query, add_runtime_options, runtime_from_args,
                                            settings_from_args)
from cmctd.artifacts import output_folder
from cmctd.cluster.commands.worlds import add_world, add_world_options, world_options, worlds_from_args
from cmctd.cluster.composers import make_composer
from cmctd.families import FAMILIES
from cmctd.planning.evaluation import knowledge_detail, run_item
from cmctd.planning.family import ItemSpec


def add_parser(sub) -> None:
    p = sub.add_parser("plan", help="plan one query with a composer and execute it",
                       description="Plan a start/goal query (or one of OGBench's tasks) with a composer, execute "
                                   "the plan in the real MuJoCo env, print a summary, and write NAME.json and "
                                   "NAME.png.")
    add_world(p)
    add_query(p, many=False)
    p.add_argument("--composer", default=None,
                   help="planner: " + "; ".join(f"{f.name} worlds: {', '.join(f.planners)} (default {f.plan_default})"
                                                for f in FAMILIES))
    p.add_argument("--seed", type=int, default=0, help="search seed (default 0)")
    add_planner_options(p)
    add_world_options(p, "plan")
    add_runtime_options(p)
    p.add_argument("--out", type=Path, default=Path("runs/plan"), help="output folder (default runs/plan)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    (family, world), = worlds_from_args(args)
    options = world_options(args, family)
    settings = settings_from_args(args)
    setup = family.load(world, settings, options)
    out = output_folder(args.out)
    tasks = (args.task,) if args.task is not None else (None if args.start_cell else (1,))
    item = family.items(setup, ItemSpec(tasks=tasks, start_cell=args.start_cell, goal_cell=args.goal_cell))[0]
    planner = make_composer(args.composer or family.plan_default, setup, settings, runtime_from_args(args),
                            args.threads)
    try:
        planner.prepare()
        run = run_item(setup, item, planner, args.seed)
        extra = planner.runtime_summary()
    finally:
        planner.close()
    result, episode = run.result, run.episode
    name = f"{result.world}-{result.planner}-{result.query}-s{args.seed}"
    knowledge = knowledge_detail(planner)
    record = {**result.to_json(), **extra, "knowledge_detail": knowledge, **setup.about,
              **family.record(setup, episode)}
    (out / f"{name}.json").write_text(json.dumps(record))
    family.draw(out / f"{name}.png", setup, run, planner,
                f"{name}: {'success' if result.success else 'failure'}, {result.steps} steps")
    if result.physical_min > 0:
        ratio = f"{result.steps_ratio:.2f}x" if result.steps_ratio else "-"
        executed = f"executed {result.steps} steps ({family.reference} {result.physical_min}, {ratio})"
    else:
        executed = f"executed {result.steps} of {episode.max_steps} steps"
    print(f"{result.world} {result.query} {planner.name} [knowledge {knowledge['label']}]: "
          f"{'SUCCESS' if result.success else 'FAILURE'}; {executed}; planning {result.planning_time:.2f} s")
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
