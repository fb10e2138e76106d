"""`cmctd-cluster dataset`: generate an offline dataset (train + validation) in the real env: a PointMaze
stitch dataset, a cube play dataset or a visual navigate dataset (`--env`)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Callable

from tqdm import tqdm

from cmctd.cluster.commands.options import at_most, output_file
from cmctd.cluster.commands.worlds import add_world, dispatch
from cmctd.planning.data_parts import default_workers
from cmctd.artifacts import cache_dir, val_path
from cmctd.pointmaze import dataset as ds
from cmctd.cube import data as play_data
from cmctd.visual import data as visual_data
from cmctd.cube.world import CUBE_ENVS, load_cube_world
from cmctd.visual.world import load_visual_world
from cmctd.pointmaze.family import maze_of
from cmctd.errors import UserError
from cmctd.pointmaze.world import load_world

#: Play data (cube envs) by default: OGBench's play sets hold 1000 (single, double), 3000 (triple) and
#: 5000 (quadruple) episodes; here fewer, sized by what 2 cores make in reasonable time (README).
PLAY_EPISODES = {"cube-single": 300, "cube-double": 500, "cube-triple": 1000, "cube-quadruple": 1000}
CAP = "about 3 min per 5000 stitch episodes, 3 s per play episode and 5 s per visual episode and process here"


def add_parser(sub) -> None:
    p = sub.add_parser("dataset", help="generate an OGBench-layout dataset (PointMaze stitch, cube play)",
                       description="Generate an offline dataset in MuJoCo: a PointMaze stitch dataset "
                                   "(--maze, OGBench's stitch protocol) or a cube play dataset (--env, "
                                   "OGBench's play protocol with its scripted plan oracle). Writes NAME.npz "
                                   "and NAME-val.npz.")
    add_world(p)
    p.add_argument("--out", type=Path, default=None,
                   help=f"training file (default: {cache_dir()}/datasets/pointmaze-MAZE-stitch-v0.npz or "
                        f"ENV-play-v0.npz)")
    p.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    p.add_argument("--episodes", type=at_most(1_000_000, CAP), default=None,
                   help=f"training episodes (default {ds.TRAIN_EPISODES} stitch; play: "
                        + ", ".join(f"{k} {v}" for k, v in PLAY_EPISODES.items())
                        + f"; visual: {visual_data.TRAIN_EPISODES} of {visual_data.EPISODE_STEPS} steps)")
    p.add_argument("--val-episodes", type=at_most(1_000_000, CAP), default=None,
                   help=f"validation episodes (default {ds.VAL_EPISODES} stitch; play: a tenth of --episodes)")
    p.add_argument("--workers", type=at_most(256, "more processes than cores only slows each down"),
                   default=None, help="processes generating play episodes (default: the CPUs this may use)")
    p.add_argument("--force", action="store_true", help="regenerate even if the files exist")
    p.add_argument("--stats", action="store_true",
                   help="only load the existing files and print their statistics (JSON)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    return dispatch(args, {"pointmaze": run_stitch, "cube": run_play, "visual": run_visual})


def _files(args: argparse.Namespace, default: Path) -> tuple[Path, Path]:
    train = Path(args.out) if args.out else default
    if train.suffix != ".npz":
        train = train.with_suffix(".npz")
    return train, val_path(train)


def _kept(args: argparse.Namespace, train: Path, val: Path) -> bool:
    """Checks the output folder; True (and says so) when both files exist and --force is not given."""
    output_file(train)
    if train.exists() and val.exists() and not args.force:
        print(f"{train} exists (use --force to regenerate, --stats to inspect)")
        return True
    return False


def run_stitch(args: argparse.Namespace, name: str) -> int:
    world = load_world(maze_of(name))
    train, val = _files(args, ds.default_dataset_path(world.name))
    if args.stats:
        for path in (train, val):
            data = ds.load_dataset(path, world.name)
            ds.check_positions(world, data, path)
            print(json.dumps({"file": str(path), **ds.dataset_stats(world, data)}))
        return 0
    if _kept(args, train, val):
        return 0
    episodes = args.episodes or ds.TRAIN_EPISODES
    val_episodes = args.val_episodes or ds.VAL_EPISODES
    t0 = time.perf_counter()
    # Train and validation draw from different seeds of the same generator.
    for path, n, seed in ((train, episodes, 2 * args.seed), (val, val_episodes, 2 * args.seed + 1)):
        with tqdm(total=n, desc=f"{world.name} {path.name}", unit="ep") as bar:
            data = ds.generate_stitch(world, n, seed, progress=lambda k: bar.update(k - bar.n))
        ds.save_dataset(path, data, world.name)
    print(f"wrote {train} and {val.name} ({episodes} + {val_episodes} episodes) "
          f"in {time.perf_counter() - t0:.0f} s")
    return 0


def run_play(args: argparse.Namespace, name: str) -> int:
    world = load_cube_world(name)
    return _run_parts(args, world, play_data.default_path(world), play_data.load_play, play_data.play_stats,
                      play_data.generate_play, PLAY_EPISODES[world.name], "play",
                      f"{play_data.EPISODE_STEPS} steps")


def run_visual(args: argparse.Namespace, name: str) -> int:
    world = load_visual_world(name)
    return _run_parts(args, world, visual_data.default_path(world), visual_data.load_visual,
                      visual_data.visual_stats, visual_data.generate_visual, visual_data.TRAIN_EPISODES, "frames",
                      f"{visual_data.EPISODE_STEPS} frames", check=lambda: world.make_env().close())


def _run_parts(args: argparse.Namespace, world, default: Path, load: Callable, stats: Callable, generate: Callable,
               episodes: int, label: str, each: str, check: Callable[[], None] | None = None) -> int:
    """A dataset made in parallel, resumable part files (`cmctd.planning.data_parts`): `--stats` reads
    the files with `load` and prints `stats`; else `generate` writes them (a tenth for validation by
    default), after `check` (e.g. that frames can be rendered: one error line before any process starts)."""
    train, val = _files(args, default)
    if args.stats:
        for path in (train, val):
            print(json.dumps({"file": str(path), **stats(world, load(path, world))}))
        return 0
    if _kept(args, train, val):
        return 0
    episodes = args.episodes or episodes
    val_episodes = args.val_episodes or max(1, episodes // 10)
    workers = args.workers or default_workers()
    if check is not None:
        check()
    t0 = time.perf_counter()
    with tqdm(total=episodes + val_episodes, desc=f"{world.name} {label}", unit="ep") as bar:
        generate(world, train, episodes, val_episodes, args.seed, workers, progress=lambda k: bar.update(k - bar.n))
    print(f"wrote {train} and {val.name} ({episodes} + {val_episodes} episodes of {each}, {workers} processes) "
          f"in {time.perf_counter() - t0:.0f} s")
    return 0
