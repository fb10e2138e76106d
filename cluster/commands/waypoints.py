"""`cmctd-cluster waypoints`: k-means waypoints of a maze's dataset (the composers' origins)."""

from __future__ import annotations

import argparse
from pathlib import Path

from cmctd.cluster.commands.options import at_most
from cmctd.cluster.commands.worlds import add_world, worlds_from_args


def add_parser(sub) -> None:
    p = sub.add_parser("waypoints", help="compute a maze's k-means waypoints from its dataset",
                       description="k-means centroids of the training dataset's positions, each snapped to "
                                   "the nearest dataset position; the Distributed and Preplan Composers' "
                                   "origins. Writes the file the composers read (the shipped one by default). "
                                   "A visual env's waypoints are written with its knowledge file "
                                   "(`cmctd-cluster knowledge --env ENV`, or `train --env ENV`).")
    add_world(p)
    p.add_argument("--count", type=at_most(10000, "a tree actor per waypoint"), default=None,
                   help="number of waypoints (default: 10 / 30 / 70 for medium / large / giant)")
    p.add_argument("--dataset", type=Path, default=None, help="training dataset (default: the generated one)")
    p.add_argument("--seed", type=int, default=0, help="k-means seed (default 0)")
    p.add_argument("--out", type=Path, default=None, help="output JSON (default: the shipped file)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    (family, world), = worlds_from_args(args)
    print(family.make_waypoints(world, args.dataset, args.out, args.count, args.seed))
    return 0
