"""`cmctd-cluster eval`: run planners on tasks x seeds in MuJoCo; table, JSON and a PNG per run."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Callable

from tqdm import tqdm

from cmctd.cluster.commands.options import (add_planner_options, add_query, add_runtime_options, add_visual_options,
                                            at_most, int_list, output_folder, refuse_visual_options, runtime_from_args,
                                            settings_from_args, visual_setup_from_args)
from cmctd.cluster.commands.queries import queries_from_args
from cmctd.cluster.composers import (COMPOSER_NAMES, VISUAL_COMPOSER_NAMES, check_planner_name, make_composer,
                                     make_visual_composer)
from cmctd.cube.world import CUBE_ENVS
from cmctd.cube.episode import TASKS, check_tasks
from cmctd.cube.planners import CUBE_PLANNERS, load_cube_setup, make_cube_planner
from cmctd.cube.plotting import save_cube_episode
from cmctd.errors import UserError
from cmctd.planning.evaluation import Run, RunResult, Summary, evaluate, evaluate_cube
from cmctd.planning.episode import MAX_EPISODE_STEPS
from cmctd.pointmaze.knowledge import mode_label
from cmctd.pointmaze.plotting import save_episode
from cmctd.visual.world import VISUAL_ENVS, is_visual_env
from cmctd.pointmaze.world import MAZES, check_maze, load_world


def add_parser(sub) -> None:
    p = sub.add_parser("eval", help="evaluate planners on PointMaze or cube tasks",
                       description="Run planners on tasks x seeds, executed in the real MuJoCo env. "
                                   "Prints a table, writes results.json and a PNG per run.")
    p.add_argument("--maze", default=None, help=f"maze or comma list of mazes ({', '.join(MAZES)})")
    p.add_argument("--env", default=None, metavar="{" + ",".join(CUBE_ENVS + VISUAL_ENVS) + "}",
                   help="cube manipulation env instead of a maze (planners: " + ", ".join(CUBE_PLANNERS)
                        + "), or a visual maze env (planners: " + ", ".join(VISUAL_COMPOSER_NAMES) + ")")
    add_visual_options(p)
    p.add_argument("--planner", default=None,
                   help=f"planner or comma list ({', '.join(COMPOSER_NAMES)}; default oracle; cube envs: "
                        f"{', '.join(CUBE_PLANNERS)}, default online)")
    p.add_argument("--controller", type=Path, default=None,
                   help="cube envs: controller checkpoint (default: the one train-controller wrote, else the shipped one)")
    add_query(p, many=True)
    p.add_argument("--seeds", type=int_list, default=[0, 1, 2], help="seeds, e.g. 0-9 (default 0-2)")
    p.add_argument("--max-steps", type=at_most(100_000, "every step is executed in MuJoCo"), default=None,
                   help=f"episode step limit (default {MAX_EPISODE_STEPS}; cube envs: OGBench's 200 / 500 / 1000 / 1000)")
    p.add_argument("--noisy", action="store_true",
                   help="OGBench's noisy start/goal instead of the paper's noise-free protocol")
    add_planner_options(p)
    add_runtime_options(p)
    p.add_argument("--out", type=Path, default=Path("runs/eval"), help="output folder (default runs/eval)")
    p.add_argument("--no-png", action="store_true", help="skip the per-run pictures")
    p.set_defaults(run=run)


def format_table(summaries: list[Summary]) -> str:
    w = max([14] + [len(s.maze) for s in summaries])
    head = (f"{'world':<{w}} {'planner':<12} {'knowledge':<10} {'runs':>4} {'success%':>8} {'steps':>7} "
            f"{'steps/min':>9} {'plan s (median)':>15}")
    rows = [head, "-" * len(head)]
    for s in summaries:
        ratio = f"{s.mean_steps_ratio:.3f}" if s.mean_steps_ratio is not None else "-"
        rows.append(f"{s.maze:<{w}} {s.planner:<12} {s.knowledge:<10} {s.runs:>4} {s.success_pct:>8.1f} "
                    f"{s.mean_steps:>7.1f} {ratio:>9} {s.median_planning_time:>15.3f}")
    notes = sorted({mode_label(s.knowledge) for s in summaries})
    return "\n".join(rows + ["knowledge " + n for n in notes])


def run(args: argparse.Namespace) -> int:
    if (args.maze is None) == (args.env is None):
        raise UserError("name one world: --maze MAZE[,MAZE...] (PointMaze) or --env ENV (cube manipulation)")
    if args.env is not None and is_visual_env(args.env):
        return run_visual(args)
    refuse_visual_options(args)
    if args.env is not None:
        return run_cube(args)
    mazes = [check_maze(m.strip()) for m in args.maze.split(",")]
    out = output_folder(args.out)
    planner_names = [check_planner_name(p.strip()) for p in (args.planner or "oracle").split(",")]
    settings = settings_from_args(args)
    runtime = runtime_from_args(args)
    worlds = {m: load_world(m) for m in mazes}
    queries = {m: queries_from_args(worlds[m], args.tasks, args.start_cell, args.goal_cell, args.random_pairs,
                                    args.pairs_seed) for m in mazes}
    # build every planner (loading its model) before any work starts, so bad input fails fast
    planners = {(m, name): make_composer(name, m, settings, runtime, args.threads)
                for m in mazes for name in planner_names}
    free_spaces = {(m, p.name): (p.knowledge.free if p.knowledge is not None else None)
                   for (m, _), p in planners.items()}
    total = sum(len(queries[m]) for m in mazes) * len(planner_names) * len(args.seeds)
    t0 = time.perf_counter()

    def draw(path: Path, run: Run, title: str) -> None:
        save_episode(path, run.episode, f"{title}\nknowledge {mode_label(run.result.knowledge)}",
                     free=free_spaces[run.result.maze, run.result.planner], trace=run.trace)

    with tqdm(total=total, desc="eval", unit="run") as bar:
        log = RunLog(out, bar, None if args.no_png else draw, {"command": " ".join(args.argv)})
        for m in mazes:
            for name in planner_names:
                planner = planners[m, name]
                try:
                    planner.prepare()
                    results = evaluate(worlds[m], planner, queries[m], args.seeds,
                                       max_steps=args.max_steps or MAX_EPISODE_STEPS,
                                       noisy=args.noisy, on_run=log)
                finally:
                    planner.close()
                log.summaries.append(Summary.of(results))
    log.write()
    print(format_table(log.summaries))
    print(f"{total} runs in {time.perf_counter() - t0:.1f} s; results in {out / 'results.json'}")
    return 0


def run_cube(args: argparse.Namespace) -> int:
    """`eval --env`: cube planners on OGBench's tasks x seeds, tracked by the learned controller."""
    for flag, given in (("--start-cell/--goal-cell", args.start_cell or args.goal_cell),
                        ("--random-pairs", args.random_pairs), ("--noisy", args.noisy)):
        if given:
            raise UserError(f"{flag} is for PointMaze; cube envs run OGBench's tasks 1-{TASKS} (--tasks)")
    tasks = check_tasks(args.tasks or list(range(1, TASKS + 1)))
    out = output_folder(args.out)
    names = [n.strip() for n in (args.planner or "online").split(",")]
    settings = settings_from_args(args)
    setup = load_cube_setup(args.env, args.checkpoint, args.controller, hold=settings.hold)
    planners = [make_cube_planner(n, setup, settings) for n in names]      # bad names fail before any work
    total = len(tasks) * len(planners) * len(args.seeds)
    t0 = time.perf_counter()
    with tqdm(total=total, desc="eval", unit="run") as bar:
        log = RunLog(out, bar, None if args.no_png else (lambda path, run, title: save_cube_episode(path, run.episode, title)),
                     {"command": " ".join(args.argv), "planner_checkpoint": setup.model.content_hash,
                      "knowledge_detail": setup.knowledge.describe()})
        for planner in planners:
            log.summaries.append(Summary.of(evaluate_cube(setup.world, planner, setup.controller, tasks, args.seeds,
                                                          max_steps=args.max_steps, on_run=log)))
    log.write()
    print(format_table(log.summaries))
    print(f"{total} runs in {time.perf_counter() - t0:.1f} s; results in {out / 'results.json'}")
    return 0


def run_visual(args: argparse.Namespace) -> int:
    """`eval --env visual-pointmaze-*`: visual planners on the maze's queries x seeds, from frames."""
    from cmctd.planning.evaluation import evaluate_all, run_visual_query
    from cmctd.visual.world import load_visual_world
    from cmctd.visual.plotting import save_visual_episode

    if args.noisy:
        raise UserError("--noisy is not supported for visual envs (the paper's protocol: no start/goal noise)")
    world = load_visual_world(args.env)
    queries = queries_from_args(world.world, args.tasks, args.start_cell, args.goal_cell, args.random_pairs,
                                args.pairs_seed)
    out = output_folder(args.out)
    names = [n.strip() for n in (args.planner or "online").split(",")]
    settings = settings_from_args(args)
    setup = visual_setup_from_args(args, settings)
    runtime = runtime_from_args(args)
    # every planner is built (its files read) before any work: bad names and files fail fast
    planners = [make_visual_composer(n, setup, settings, runtime, args.threads) for n in names]
    total = len(queries) * len(planners) * len(args.seeds)
    free = setup.knowledge.positions.free
    t0 = time.perf_counter()
    with tqdm(total=total, desc="eval", unit="run") as bar:
        log = RunLog(out, bar, None if args.no_png else (lambda path, run, title: save_visual_episode(
            path, run.episode, title, free=free, trace=run.trace)),
                     {"command": " ".join(args.argv), "planner_checkpoint": setup.model.content_hash,
                      "vision_checkpoint": setup.vision.content_hash, "knowledge_detail": setup.knowledge.describe()})
        for planner in planners:
            try:
                planner.prepare()
                log.summaries.append(Summary.of(evaluate_all(queries, args.seeds, lambda q, seed: run_visual_query(
                    world, q, planner, setup.vision, seed, max_steps=args.max_steps or MAX_EPISODE_STEPS,
                    full_speed=not args.learned_speed), log)))
            finally:
                planner.close()
    log.write()
    print(format_table(log.summaries))
    print(f"{total} runs in {time.perf_counter() - t0:.1f} s; results in {out / 'results.json'}")
    return 0


class RunLog:
    """What eval does as each run finishes: keep its result, rewrite results.json (nothing computed is
    lost to a later failure), draw its PNG with `draw(path, run, title)` unless None, advance the bar."""

    def __init__(self, out: Path, bar, draw: Callable[[Path, Run, str], None] | None, about: dict | None = None):
        self.out, self.bar, self.draw = out, bar, draw
        self.about = about or {}             # what produced these runs (command, planner files)
        self.results: list[RunResult] = []
        self.summaries: list[Summary] = []

    def __call__(self, run: Run) -> None:
        r = run.result
        self.results.append(r)
        self.write()
        if self.draw is not None:
            self.draw(self.out / f"{r.maze}-{r.planner}-{r.query}-s{r.seed}.png", run,
                      f"{r.maze} {r.planner} {r.query} seed {r.seed}: {'success' if r.success else 'failure'}, "
                      f"{r.steps} steps")
        self.bar.set_postfix(success=f"{100 * sum(x.success for x in self.results) / len(self.results):.0f}%")
        self.bar.update(1)

    def write(self) -> None:
        _write_json(self.out / "results.json", self.results, self.summaries, self.about)


def _write_json(path: Path, results: list[RunResult], summaries: list[Summary], about: dict) -> None:
    from dataclasses import asdict

    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({**about, "summaries": [asdict(s) for s in summaries],
                               "runs": [r.to_json() for r in results]}, indent=1))
    tmp.replace(path)
