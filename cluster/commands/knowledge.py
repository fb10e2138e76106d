"""`cmctd-cluster knowledge`: estimate a maze's free space and speed limit from its dataset alone."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from cmctd.cluster.commands.options import output_file
from cmctd.cluster.commands.worlds import add_world, dispatch
from cmctd.pointmaze.family import maze_of
from cmctd.pointmaze import dataset as ds
from cmctd.pointmaze import knowledge_file
from cmctd.pointmaze import occupancy
from cmctd.errors import UserError
from cmctd.pointmaze.world import check_maze


def add_parser(sub) -> None:
    p = sub.add_parser("knowledge", help="estimate free space and speed from a maze's dataset (data knowledge)",
                       description="Estimate what the planners know of a maze from its offline dataset alone: "
                                   "the per-step speed limit and the free space (visited positions on a "
                                   "lattice one top-speed step apart, closed with a small radius). Writes the "
                                   "knowledge file the planners read in the default `data` mode (npz, "
                                   "content-hashed). The env's map is only used, with --compare, to report how "
                                   "the estimate differs from it.")
    add_world(p, families=("pointmaze", "visual"))
    p.add_argument("--vision", type=Path, default=None,
                   help="visual envs: vision checkpoint (default: the one train-vision wrote, else the shipped one)")
    p.add_argument("--dataset", type=Path, default=None, help="training dataset (default: the generated one)")
    p.add_argument("--out", type=Path, default=None,
                   help="knowledge file (default: $CMCTD_HOME/knowledge/MAZE-knowledge.npz)")
    p.add_argument("--compare", action="store_true",
                   help="also report the estimate against the env map (evaluator's view; the file does not "
                        "depend on it)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    return dispatch(args, {"pointmaze": run_maze, "visual": run_visual})


def run_maze(args: argparse.Namespace, name: str) -> int:
    if args.vision is not None:
        raise UserError("--vision is for visual envs (visual-pointmaze-medium, visual-pointmaze-large)")
    maze = maze_of(name)
    out = output_file(args.out or knowledge_file.default_path(maze))
    path = args.dataset or ds.default_dataset_path(maze)
    if not Path(path).is_file():
        raise UserError(f"no dataset {path}; generate it with `cmctd-cluster dataset --maze {maze}`")
    data = ds.load_dataset(path, maze)
    est = occupancy.estimate(ds.episodes_of(data))
    settings = {"speed_quantile": occupancy.SPEED_QUANTILE, "close_radius": occupancy.CLOSE_RADIUS,
                "min_connected": occupancy.MIN_CONNECTED}
    name = Path(path).name.removesuffix(".npz")
    key = knowledge_file.write(out, maze, name, knowledge_file.fingerprint(np.asarray(data["observations"], dtype=np.float32)),
                               est, settings)
    summary = {"maze": maze, "file": str(out), "key": key, "dataset": name, "episodes": est.episodes,
               "speed": round(est.speed, 6), "visited_points": est.visited_points, "free_points": est.free_points,
               "bytes": out.stat().st_size}
    if args.compare:
        summary["against_map"] = compare_with_map(maze, est.free)
    print(json.dumps(summary, indent=1))
    return 0


def compare_with_map(maze: str, free) -> dict:
    """The evaluator's check of an estimate: its free points against the env map's free lattice."""
    from cmctd.pointmaze.world import load_world

    truth = load_world(maze).geometry
    pts = free.points.reshape(-1, 2)
    est = free.mask.reshape(-1)
    clearance = truth.wall_clearance(pts)
    real = clearance >= truth.radius
    return {"map_free_points": int(truth.free_space.mask.sum()),
            "estimated_free_in_map_free": int((est & real).sum()),
            "estimated_free_off_map_free": int((est & ~real).sum()),
            "estimated_free_in_walls": int((est & (clearance <= 0)).sum()),
            "min_wall_clearance_of_estimate": round(float(clearance[est].min()), 3),
            "map_free_missed": int((~est & real).sum())}


def run_visual(args: argparse.Namespace, name: str) -> int:
    """`knowledge --env visual-*`: the estimate from the vision checkpoint's positions of the frames."""
    from cmctd.visual import data as visual_data
    from cmctd.visual.world import load_visual_world
    from cmctd.visual.files import frames_fingerprint, load_world_vision, plan_states, write_visual_knowledge

    if args.compare:
        raise UserError("--compare is for PointMaze")
    world = load_visual_world(name)
    vision = load_world_vision(world, args.vision)
    out = output_file(args.out or knowledge_file.default_path(world.name))
    data = visual_data.load_visual(args.dataset or visual_data.default_path(world), world)
    states = plan_states(vision, data["observations"], visual_data.EPISODE_STEPS)
    summary = write_visual_knowledge(world, vision, states, out, frames_fingerprint(data["observations"]))
    print(json.dumps({"env": world.name, **summary}, indent=1))
    return 0
