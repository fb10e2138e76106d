"""`cmctd-cluster waypoints`: k-means waypoints of a maze's dataset (the composers' origins)."""

from __future__ import annotations

import argparse
from pathlib import Path

from cmctd.cluster.commands.options import at_most, output_file
from cmctd.cluster.commands.worlds import add_world, dispatch
from cmctd.pointmaze.family import maze_of
from cmctd.pointmaze import dataset as ds
from cmctd.search.waypoints import WAYPOINT_COUNTS, compute_waypoints, save_waypoints, waypoints_path
from cmctd.pointmaze.world import load_world


def add_parser(sub) -> None:
    p = sub.add_parser("waypoints", help="compute a maze's k-means waypoints from its dataset",
                       description="k-means centroids of the training dataset's positions, each snapped to "
                                   "the nearest dataset position; the Distributed and Preplan Composers' "
                                   "origins. Writes the file the composers read (the shipped one by default). "
                                   "A visual env's waypoints are written with its knowledge file "
                                   "(`cmctd-cluster knowledge --env ENV`, or `train --env ENV`).")
    add_world(p, families=("pointmaze",))
    p.add_argument("--count", type=at_most(10000, "a tree actor per waypoint"), default=None,
                   help="number of waypoints (default: 10 / 30 / 70 for medium / large / giant)")
    p.add_argument("--dataset", type=Path, default=None, help="training dataset (default: the generated one)")
    p.add_argument("--seed", type=int, default=0, help="k-means seed (default 0)")
    p.add_argument("--out", type=Path, default=None, help="output JSON (default: the shipped file)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    return dispatch(args, {"pointmaze": run_maze})


def run_maze(args: argparse.Namespace, name: str) -> int:
    world = load_world(maze_of(name))
    out = output_file(args.out or waypoints_path(world.name))
    path = args.dataset or ds.default_dataset_path(world.name)
    data = ds.load_dataset(path, world.name)
    ds.check_positions(world, data, path)
    k = args.count or WAYPOINT_COUNTS[world.name]
    points = compute_waypoints(data["observations"], k, args.seed)
    save_waypoints(out, world.name, points, f"k-means (k={k}, seed {args.seed}) of {path.name}")
    free = world.geometry.wall_clearance(points)
    print(f"{world.name}: {k} waypoints, min wall clearance {free.min():.2f}; wrote {out}")
    return 0
