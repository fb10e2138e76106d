"""Argument types shared by several sub-commands."""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from cmctd.cluster.composers import RuntimeOptions
from cmctd.errors import UserError
from cmctd.search.knowledge import DEFAULT_MODE, MODES, PRIVILEGED, check_mode
from cmctd.search.tree import PROGRESS
from cmctd.planning.settings import PlannerSettings
from cmctd.diffusion.schedule import NUM_LEVELS
from cmctd.runtime.graph_search import SearchSettings


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports bad arguments as one `error:` line (exit 2) instead of usage plus error."""

    def error(self, message: str):
        print(f"error: {message} (see `{self.prog} --help`)", file=sys.stderr)
        raise SystemExit(2)


#: Caps on the numbers a user passes: far above any useful setting, far below what would hang a run.
MAX_SAMPLES = 4096
MAX_BUDGET = 100_000
MAX_LIST = 10_000


def int_list(text: str) -> list[int]:
    """'1-5' -> [1..5]; '0,2,4' -> [0, 2, 4]; '3' -> [3]; ranges and commas mix."""
    values: list[int] = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m or (m.group(2) is not None and int(m.group(2)) < int(m.group(1))):
            raise argparse.ArgumentTypeError(f"{text!r} is not a list like 1-5 or 0,2,4")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if len(values) + hi - lo + 1 > MAX_LIST:
            raise argparse.ArgumentTypeError(f"{text!r} names more than {MAX_LIST:,} values")
        values.extend(range(lo, hi + 1))
    return values


def float_list(text: str) -> tuple[float, ...]:
    """'0,0.5,1' -> (0.0, 0.5, 1.0): non-negative numbers."""
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a list of numbers like 0,0.5,1") from None
    if not all(v >= 0 for v in values):       # also rejects nan
        raise argparse.ArgumentTypeError(f"{text!r}: levels must be non-negative")
    return values


def positive_int(text: str, *, zero: bool = False) -> int:
    """A whole number above zero (or at least zero, with `zero`)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < (0 if zero else 1):
        raise argparse.ArgumentTypeError(f"{text!r} must be {'zero or more' if zero else 'positive'}")
    return value


def at_most(limit: int, why: str, *, zero: bool = False):
    """An argparse type: a positive whole number (or zero, with `zero`) no larger than `limit`; `why` says
    what a larger one would do (a huge value would otherwise run for hours or exhaust memory before
    anything says so)."""

    def parse(text: str) -> int:
        value = positive_int(text, zero=zero)
        if value > limit:
            raise argparse.ArgumentTypeError(f"{value} is more than {limit:,}: {why}")
        return value

    return parse


def add_query(parser: argparse.ArgumentParser, many: bool) -> None:
    """--tasks/--task, or an arbitrary pair with --start-cell/--goal-cell (row,column)."""
    if many:
        parser.add_argument("--tasks", type=int_list, default=None,
                            help="evaluation tasks, e.g. 1-5 (default: all five)")
    else:
        parser.add_argument("--task", type=int, default=None, help="evaluation task 1-5")
    parser.add_argument("--start-cell", metavar="I,J", help="custom start cell (row,column)")
    parser.add_argument("--goal-cell", metavar="I,J", help="custom goal cell (row,column)")
    if many:
        parser.add_argument("--random-pairs", type=at_most(10000, "more pairs than a maze's free cells make"), default=0, metavar="N",
                            help="N random free-cell pairs at least 4 cells apart instead of the tasks")
        parser.add_argument("--pairs-seed", type=int, default=0, help="seed of --random-pairs (default 0)")


def add_knowledge(p: argparse.ArgumentParser) -> None:
    """--knowledge MODE and --knowledge-file: what the planners know of the world (`cmctd.pointmaze.knowledge`)."""
    p.add_argument("--knowledge", default=DEFAULT_MODE, metavar="{" + ",".join(MODES) + "}",
                   help="what the planners know of the world: 'data' (default: free space and speed estimated "
                        "from the dataset), 'paper' (the paper's agent: warp-only reward, straight-line "
                        f"progress, raw plans executed), 'map' (ablation, {PRIVILEGED}), 'paper-map' (the paper's "
                        f"agent refusing plans through the map's walls: the ceiling of a model that has learned "
                        f"them; {PRIVILEGED})")
    p.add_argument("--knowledge-file", type=Path, default=None,
                   help="data knowledge file (default: the one `cmctd-cluster knowledge` wrote, else the shipped one)")


def add_planner_options(p: argparse.ArgumentParser) -> None:
    """The settings of the learned planners (`PlannerSettings`), shared by eval and plan."""
    add_knowledge(p)
    p.add_argument("--checkpoint", type=Path, default=None,
                   help="model checkpoint (default: the one shipped for each maze)")
    p.add_argument("--samples", type=at_most(MAX_SAMPLES, "a planning call denoises its candidates together; the "
                   "model server runs at most 512 rows per forward pass"), default=None,
                   help="candidates per planning call (default: per planner; replan 1)")
    p.add_argument("--ddim-steps", type=at_most(NUM_LEVELS, f"the model knows {NUM_LEVELS} noise levels"), default=PlannerSettings.ddim_steps,
                   help=f"DDIM steps per plan (default {PlannerSettings.ddim_steps})")
    p.add_argument("--budget", type=at_most(MAX_BUDGET, "each expansion is a denoising call"), default=PlannerSettings.budget,
                   help=f"search expansions per query (default {PlannerSettings.budget})")
    p.add_argument("--max-concat", type=at_most(100, "a stitched plan of more than 100 plans outlasts any episode"), default=PlannerSettings.max_concat,
                   help=f"plans per stitched plan (default {PlannerSettings.max_concat})")
    p.add_argument("--fixed-guidance", type=float, default=None,
                   help="ablation: one guidance scale instead of the maze's guidance set")
    p.add_argument("--guidance-set", type=float_list, default=None, metavar="LEVELS",
                   help="guidance levels a node expansion spreads its candidates over, e.g. 0.5,1,2,3,4 "
                        "(the paper's giant set; default: the maze's set, see cmctd/guidance.py)")
    p.add_argument("--progress", choices=PROGRESS, default=None,
                   help="how the search compares plans that do not arrive: free (default: distance through "
                        "the known free space), straight (ablation: straight-line distance, MCTD's) or novelty "
                        "(ablation: the new ground a plan covers, the authors' released code's rule)")
    p.add_argument("--straight-progress", action="store_true",
                   help="the same as --progress straight (kept for this release)")
    p.add_argument("--no-final-push", action="store_true",
                   help="ablation: no guidance push on the denoiser's last level (the plan itself), its share "
                        "spread over the others")
    p.add_argument("--no-fast-replanning", action="store_true",
                   help="ablation: score a node by its own plan only")
    p.add_argument("--no-adopt-rollouts", action="store_true",
                   help="ablation: a fast-replanning rollout that arrives only scores its node, as in the "
                        "paper; the search ends when an expansion's own plan arrives (default: the arriving "
                        "rollout's plans join the tree and the search ends with them)")
    p.add_argument("--no-shortcut", action="store_true",
                   help="execute the raw diffusion plan instead of its shortcut at top speed")
    p.add_argument("--threads", type=at_most(256, "more torch threads than any machine's cores"), default=1,
                   help="torch threads for sampling (default 1: measured fastest per process here)")


def add_runtime_options(p: argparse.ArgumentParser) -> None:
    """Where the Distributed Composer's trees run, and its search limits."""
    g = p.add_argument_group("graph composers (distributed, preplan)")
    g.add_argument("--address", default=None,
                   help="Ray cluster: 'auto' or HOST:PORT of a `ray start --head` (default: $RAY_ADDRESS, "
                        "else an embedded single-node Ray started for this command)")
    g.add_argument("--backend", default="ray", help="'ray' (tree actors, default) or 'inprocess' (no Ray)")
    g.add_argument("--tree-iterations", type=at_most(MAX_BUDGET, "each iteration is a denoising call"), default=SearchSettings.iterations,
                   help=f"search cap per tree (default {SearchSettings.iterations}, as the paper)")
    g.add_argument("--per-call", type=at_most(MAX_BUDGET, "more iterations per call than the search cap"), default=SearchSettings.per_call,
                   help=f"tree iterations per tree call / round (default {SearchSettings.per_call})")
    g.add_argument("--lookahead", type=at_most(100, "more rounds ahead than any search runs", zero=True),
                   default=RuntimeOptions.lookahead,
                   help=f"tree rounds, in the search's reading order, the Ray back end keeps started beyond "
                        f"the one the search waits for (default {RuntimeOptions.lookahead}; more makes larger "
                        f"batches and, when the search stops early, more rounds computed and never read)")
    g.add_argument("--epsilon", type=float, default=SearchSettings.epsilon,
                   help=f"connection distance to another origin (default {SearchSettings.epsilon})")
    g.add_argument("--first-fit", action="store_true",
                   help="stop at the first stitched plan that fits the length limit (the paper's rule; default: "
                        "read the rest of that round's tree reports and keep the shortest plan that fits)")


    g = p.add_argument_group("preplan composer")
    g.add_argument("--graph", type=Path, default=None,
                   help="plan graph file (default: the one `build-graph` wrote, else the shipped one)")
    g.add_argument("--neighbours", type=at_most(1000, "more waypoints than any plan graph holds"), default=RuntimeOptions.neighbours,
                   help=f"waypoints near the start and near the goal a query links to (default "
                        f"{RuntimeOptions.neighbours})")
    g.add_argument("--query-iterations", type=at_most(MAX_BUDGET, "each iteration is a denoising call"), default=RuntimeOptions.query.iterations,
                   help=f"search cap per query tree (default {RuntimeOptions.query.iterations})")


def runtime_from_args(args: argparse.Namespace) -> RuntimeOptions:
    if not args.epsilon > 0:
        raise UserError(f"--epsilon must be positive, got {args.epsilon}")
    finish = not args.first_fit
    dc = SearchSettings(iterations=args.tree_iterations, per_call=args.per_call, epsilon=args.epsilon, finish_round=finish)
    query = SearchSettings(iterations=args.query_iterations, per_call=1, epsilon=args.epsilon, finish_round=finish)
    return RuntimeOptions(backend=args.backend, address=args.address, dc=dc, graph=args.graph,
                          neighbours=args.neighbours, query=query, lookahead=args.lookahead)


def settings_from_args(args: argparse.Namespace) -> PlannerSettings:
    """The planner settings of the parsed flags; also sets torch's thread count (process-wide)."""
    import torch

    torch.set_num_threads(args.threads)
    return PlannerSettings(knowledge=check_mode(args.knowledge), knowledge_file=args.knowledge_file,
                           checkpoint=args.checkpoint, samples=args.samples, ddim_steps=args.ddim_steps,
                           budget=args.budget, max_concat=args.max_concat,
                           fixed_guidance=args.fixed_guidance, guidance_set=args.guidance_set,
                           progress=args.progress or ("straight" if args.straight_progress else None),
                           fast_replanning=not args.no_fast_replanning, final_push=not args.no_final_push,
                           adopt_rollouts=not args.no_adopt_rollouts,
                           shortcut=not args.no_shortcut)


class Bars:
    """Progress bars for a family's long jobs (`cmctd.planning.family.Progress`): `bars(description,
    total)` opens one and returns the callback that takes the count done so far; `close()` ends them."""

    def __init__(self, unit: str = "ep"):
        self.unit, self.open = unit, []

    def __call__(self, description: str, total: int):
        from tqdm import tqdm

        if self.open:                              # one at a time: the last one is done
            self.open.pop().close()
        bar = tqdm(total=total, desc=description, unit=self.unit)
        self.open.append(bar)
        return lambda k: bar.update(k - bar.n)

    def close(self) -> None:
        while self.open:
            self.open.pop().close()
