"""`cmctd-cluster dataset`: generate an offline dataset (train + validation) in the real env: a PointMaze
stitch dataset (`--maze`) or a cube play dataset (`--env`)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from tqdm import tqdm

from cmctd.cluster.commands.options import add_maze, at_most, output_file
from cmctd.artifacts import cache_dir, val_path
from cmctd.pointmaze import dataset as ds
from cmctd.cube import data as play_data
from cmctd.visual import data as visual_data
from cmctd.cube.world import CUBE_ENVS, load_cube_world
from cmctd.visual.world import VISUAL_ENVS, is_visual_env, load_visual_world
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
    add_maze(p, required=False)
    p.add_argument("--env", metavar="{" + ",".join(CUBE_ENVS + VISUAL_ENVS) + "}", default=None,
                   help="cube manipulation env (play data) or visual maze env (navigate data, 64×64 frames)")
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
    if (args.maze is None) == (args.env is None):
        raise UserError("name one world: --maze MAZE (PointMaze stitch data) or --env ENV (cube play data)")
    if args.env and is_visual_env(args.env):
        return run_visual(args)
    return run_play(args) if args.env else run_stitch(args)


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


def run_stitch(args: argparse.Namespace) -> int:
    world = load_world(args.maze)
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


def run_play(args: argparse.Namespace) -> int:
    world = load_cube_world(args.env)
    train, val = _files(args, play_data.default_path(world))
    if args.stats:
        for path in (train, val):
            data = play_data.load_play(path, world)
            print(json.dumps({"file": str(path), **play_data.play_stats(world, data)}))
        return 0
    if _kept(args, train, val):
        return 0
    episodes = args.episodes or PLAY_EPISODES[world.name]
    val_episodes = args.val_episodes or max(1, episodes // 10)
    workers = args.workers or play_data.default_workers()
    t0 = time.perf_counter()
    with tqdm(total=episodes + val_episodes, desc=f"{world.name} play", unit="ep") as bar:
        play_data.generate_play(world, train, episodes, val_episodes, args.seed, workers,
                                progress=lambda k: bar.update(k - bar.n))
    print(f"wrote {train} and {val.name} ({episodes} + {val_episodes} episodes of {play_data.EPISODE_STEPS} "
          f"steps, {workers} processes) in {time.perf_counter() - t0:.0f} s")
    return 0


def run_visual(args: argparse.Namespace) -> int:
    world = load_visual_world(args.env)
    train, val = _files(args, visual_data.default_path(world))
    if args.stats:
        for path in (train, val):
            data = visual_data.load_visual(path, world)
            print(json.dumps({"file": str(path), **visual_data.visual_stats(world, data)}))
        return 0
    if _kept(args, train, val):
        return 0
    episodes = args.episodes or visual_data.TRAIN_EPISODES
    val_episodes = args.val_episodes or max(1, episodes // 10)
    workers = args.workers or play_data.default_workers()
    world.make_env().close()                       # no renderer: one error line before any process starts
    t0 = time.perf_counter()
    with tqdm(total=episodes + val_episodes, desc=f"{world.name} frames", unit="ep") as bar:
        visual_data.generate_visual(world, train, episodes, val_episodes, args.seed, workers,
                                    progress=lambda k: bar.update(k - bar.n))
    print(f"wrote {train} and {val.name} ({episodes} + {val_episodes} episodes of {visual_data.EPISODE_STEPS} "
          f"frames, {workers} processes) in {time.perf_counter() - t0:.0f} s")
    return 0
