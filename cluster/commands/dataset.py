"""`cmctd-cluster dataset`: generate a world's offline dataset (train + validation) in the real env, by its
family's protocol (`Family.make_dataset`: PointMaze stitch data, cube play data, visual navigate frames)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from cmctd.artifacts import cache_dir, output_file, val_path
from cmctd.cluster.commands.options import Bars, at_most
from cmctd.cluster.commands.worlds import add_world, worlds_from_args
from cmctd.planning.family import DatasetRequest, Family

CAP = "about 3 min per 5000 stitch episodes, 3 s per play episode and 5 s per visual episode and process here"


def add_parser(sub) -> None:
    p = sub.add_parser("dataset", help="generate an OGBench-layout dataset of a world",
                       description="Generate an offline dataset in MuJoCo by the world's protocol: a PointMaze "
                                   "stitch dataset (OGBench's stitch protocol), a cube play dataset (OGBench's "
                                   "play protocol with its scripted plan oracle) or a visual navigate dataset "
                                   "(64x64 frames). Writes NAME.npz and NAME-val.npz; parallel ones resume.")
    add_world(p)
    p.add_argument("--out", type=Path, default=None,
                   help=f"training file (default: {cache_dir()}/datasets/ the world's OGBench dataset name .npz)")
    p.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    p.add_argument("--episodes", type=at_most(1_000_000, CAP), default=None,
                   help="training episodes (default: the world's; PointMaze 5000, cube-single 300, visual 200)")
    p.add_argument("--val-episodes", type=at_most(1_000_000, CAP), default=None,
                   help="validation episodes (default: PointMaze 500; others a tenth of --episodes)")
    p.add_argument("--workers", type=at_most(256, "more processes than cores only slows each down"),
                   default=None, help="processes generating cube and visual episodes (default: the CPUs this may use)")
    p.add_argument("--force", action="store_true", help="regenerate even if the files exist")
    p.add_argument("--stats", action="store_true",
                   help="only load the existing files and print their statistics (JSON)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    (family, world), = worlds_from_args(args)
    train = Path(args.out) if args.out else family.dataset_path(world)
    if train.suffix != ".npz":
        train = train.with_suffix(".npz")
    val = val_path(train)
    if args.stats:
        for path in (train, val):
            print(json.dumps({"file": str(path), **family.dataset_stats(world, path)}))
        return 0
    output_file(train)
    if train.exists() and val.exists() and not args.force:
        print(f"{train} exists (use --force to regenerate, --stats to inspect)")
        return 0
    make(family, world, train, DatasetRequest(args.episodes, args.val_episodes, args.seed, args.workers))
    return 0


def make(family: Family, world: str, train: Path, request: DatasetRequest) -> None:
    """`family.make_dataset` with progress bars and the line saying what was written."""
    t0 = time.perf_counter()
    bars = Bars()
    try:
        made = family.make_dataset(world, train, request, bars)
    finally:
        bars.close()
    print(f"wrote {train} and {val_path(train).name} ({made}) in {time.perf_counter() - t0:.0f} s")
