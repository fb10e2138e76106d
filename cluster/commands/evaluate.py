"""`cmctd-cluster eval`: run planners on tasks x seeds of one or more worlds (of any families) in MuJoCo;
table, JSON and a PNG per run."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Callable

from tqdm import tqdm

from cmctd.cluster.commands.options import (add_planner_options, add_query, add_runtime_options, at_most, int_list,
                                            runtime_from_args, settings_from_args)
from cmctd.artifacts import output_folder, versions
from cmctd.cluster.commands.worlds import add_world, add_world_options, world_options, worlds_from_args
from cmctd.cluster.composers import make_composer
from cmctd.families import FAMILIES
from cmctd.planning.episode import MAX_EPISODE_STEPS
from cmctd.planning.evaluation import Summary, evaluate, knowledge_detail
from cmctd.planning.run import Run, RunResult
from cmctd.planning.family import ItemSpec


def add_parser(sub) -> None:
    p = sub.add_parser("eval", help="evaluate planners on tasks of one or more worlds",
                       description="Run planners on tasks x seeds, executed in the real MuJoCo env. "
                                   "Prints a table, writes results.json and a PNG per run.")
    add_world(p, many=True)
    p.add_argument("--planner", default=None,
                   help="planner or comma list; " + "; ".join(
                       f"{f.name} worlds: {', '.join(f.planners)} (default {f.eval_default})" for f in FAMILIES))
    add_query(p, many=True)
    p.add_argument("--seeds", type=int_list, default=[0, 1, 2], help="seeds, e.g. 0-9 (default 0-2)")
    p.add_argument("--max-steps", type=at_most(100_000, "every step is executed in MuJoCo"), default=None,
                   help=f"episode step limit (default {MAX_EPISODE_STEPS}; cube worlds: OGBench's 200 / 500 / 1000 / "
                        "1000)")
    p.add_argument("--noisy", action="store_true",
                   help="OGBench's noisy start/goal instead of the paper's noise-free protocol")
    add_planner_options(p)
    add_world_options(p, "eval")
    add_runtime_options(p)
    p.add_argument("--out", type=Path, default=Path("runs/eval"), help="output folder (default runs/eval)")
    p.add_argument("--no-png", action="store_true", help="skip the per-run pictures")
    p.set_defaults(run=run)


def format_table(summaries: list[Summary], labels: list[str]) -> str:
    """The eval table, then one line per knowledge the planners ran with (`labels`: how each says it)."""
    w = max([14] + [len(s.world) for s in summaries])
    head = (f"{'world':<{w}} {'planner':<12} {'knowledge':<10} {'runs':>4} {'success%':>8} {'steps':>7} "
            f"{'steps/min':>9} {'plan s (median)':>15}")
    rows = [head, "-" * len(head)]
    for s in summaries:
        ratio = f"{s.mean_steps_ratio:.3f}" if s.mean_steps_ratio is not None else "-"
        rows.append(f"{s.world:<{w}} {s.planner:<12} {s.knowledge:<10} {s.runs:>4} {s.success_pct:>8.1f} "
                    f"{s.mean_steps:>7.1f} {ratio:>9} {s.median_planning_time:>15.3f}")
    return "\n".join(rows + ["knowledge " + n for n in sorted(set(labels))])


def run(args: argparse.Namespace) -> int:
    worlds = worlds_from_args(args, many=True)
    named = [f for f, _ in worlds]
    settings = settings_from_args(args)
    runtime = runtime_from_args(args)
    spec = ItemSpec(tasks=tuple(args.tasks) if args.tasks else None, start_cell=args.start_cell,
                    goal_cell=args.goal_cell, random_pairs=args.random_pairs, pairs_seed=args.pairs_seed,
                    noisy=args.noisy)
    setups = [family.load(world, settings, world_options(args, family, named)) for family, world in worlds]
    items = {s.name: s.family.items(s, spec) for s in setups}
    out = output_folder(args.out)
    # every planner is built (its files read) before any work: bad names and files fail fast
    planners = [(s, make_composer(name.strip(), s, settings, runtime, args.threads)) for s in setups
                for name in (args.planner or s.family.eval_default).split(",")]
    total = sum(len(items[s.name]) for s, _ in planners) * len(args.seeds)
    t0 = time.perf_counter()
    about = {"command": " ".join(args.argv), "versions": versions()}
    if len(setups) == 1:
        about.update(setups[0].about)
    elif any(s.about for s in setups):
        about["worlds"] = {s.name: s.about for s in setups if s.about}
    drawn = {(s.name, p.name): (s, p) for s, p in planners}

    def draw(path: Path, run: Run, title: str) -> None:
        setup, planner = drawn[run.result.world, run.result.planner]
        setup.family.draw(path, setup, run, planner, title)

    with tqdm(total=total, desc="eval", unit="run") as bar:
        log = RunLog(out, bar, None if args.no_png else draw, about)
        for setup, planner in planners:
            try:
                planner.prepare()
                results = evaluate(setup, planner, items[setup.name], args.seeds, max_steps=args.max_steps,
                                   noisy=args.noisy, on_run=log)
            finally:
                planner.close()
            log.summaries.append(Summary.of(results))
    log.write()
    print(format_table(log.summaries, [knowledge_detail(p)["label"] for _, p in planners]))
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
            self.draw(self.out / f"{r.world}-{r.planner}-{r.query}-s{r.seed}.png", run,
                      f"{r.world} {r.planner} {r.query} seed {r.seed}: {'success' if r.success else 'failure'}, "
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
