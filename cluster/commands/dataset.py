"""`cmctd-cluster dataset`: generate a stitch dataset (train + validation) in the real env."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from tqdm import tqdm

from cmctd.cluster.commands.options import add_maze, at_most, output_file
from cmctd import dataset as ds
from cmctd.worlds import load_world


def add_parser(sub) -> None:
    p = sub.add_parser("dataset", help="generate an OGBench-layout stitch dataset",
                       description="Generate a PointMaze stitch dataset (OGBench protocol) in MuJoCo. "
                                   "Writes NAME.npz and NAME-val.npz.")
    add_maze(p)
    p.add_argument("--out", type=Path, default=None,
                   help=f"training file (default: {ds.cache_dir()}/datasets/pointmaze-MAZE-stitch-v0.npz)")
    p.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    p.add_argument("--episodes", type=at_most(1_000_000, "about 3 min per 5000 episodes here"), default=ds.TRAIN_EPISODES,
                   help=f"training episodes (default {ds.TRAIN_EPISODES})")
    p.add_argument("--val-episodes", type=at_most(1_000_000, "about 3 min per 5000 episodes here"), default=ds.VAL_EPISODES,
                   help=f"validation episodes (default {ds.VAL_EPISODES})")
    p.add_argument("--force", action="store_true", help="regenerate even if the files exist")
    p.add_argument("--stats", action="store_true",
                   help="only load the existing files and print their statistics (JSON)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    world = load_world(args.maze)
    train = Path(args.out) if args.out else ds.default_dataset_path(world.name)
    if train.suffix != ".npz":
        train = train.with_suffix(".npz")
    val = ds.val_path(train)
    if args.stats:
        for path in (train, val):
            data = ds.load_dataset(path, world.name)
            ds.check_positions(world, data, path)
            print(json.dumps({"file": str(path), **ds.dataset_stats(world, data)}))
        return 0
    output_file(train)
    if train.exists() and val.exists() and not args.force:
        print(f"{train} exists (use --force to regenerate, --stats to inspect)")
        return 0
    t0 = time.perf_counter()
    # Train and validation draw from different seeds of the same generator.
    for path, episodes, seed in ((train, args.episodes, 2 * args.seed), (val, args.val_episodes, 2 * args.seed + 1)):
        with tqdm(total=episodes, desc=f"{world.name} {path.name}", unit="ep") as bar:
            data = ds.generate_stitch(world, episodes, seed, progress=lambda n: bar.update(n - bar.n))
        ds.save_dataset(path, data, world.name)
    print(f"wrote {train} and {val.name} ({args.episodes} + {args.val_episodes} episodes) "
          f"in {time.perf_counter() - t0:.0f} s")
    return 0
