"""The PointMaze family record: OGBench's medium / large / giant mazes (stitch data), their planners'
defaults and the hooks shared code calls (`cmctd.planning.family.Family`)."""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from cmctd.artifacts import output_file, val_path
from cmctd.diffusion.model import load_model, shipped_checkpoint
from cmctd.diffusion.model_server import load_server
from cmctd.diffusion.network import NetConfig, grid_extent
from cmctd.errors import UserError
from cmctd.planning.episode import MAX_EPISODE_STEPS
from cmctd.planning.run import Run
from cmctd.planning.family import (DatasetRequest, ItemSpec, PlannerDefaults, Progress, Setup, TrainingSet,
                                   WorldOption, world_named)
from cmctd.planning import dataset_file
from cmctd.pointmaze import dataset as ds
from cmctd.pointmaze import knowledge_file, occupancy
from cmctd.planning.planner import Planner
from cmctd.planning.settings import PlannerSettings
from cmctd.pointmaze.episode import MazeEpisode
from cmctd.search.knowledge import mode_label
from cmctd.pointmaze.knowledge_file import load_knowledge
from cmctd.pointmaze.oracle import OraclePlanner
from cmctd.pointmaze.plotting import save_episode
from cmctd.pointmaze.world import MAZES, Query, load_world, queries_of
from cmctd.search.waypoints import WAYPOINT_COUNTS, compute_waypoints, load_waypoints, save_waypoints, waypoints_path

PREFIX = "pointmaze-"
#: Guidance sets per maze. Medium and large: the paper's (appendix C.4.1, adopted from MCTD). Giant: the
#: same set, not the paper's {0.5, 1, 2, 3, 4}: with our model and guidance units, best-of-50 from the
#: giant task starts over the paper's set gave 18-26 % plans clear of walls (3 starts), unguided plans
#: 80-86 % with as much progress along the maze, and Online Composer trees on the 5 giant tasks, seed 0,
#: reached 1 of 5 goals with the paper's set and 4 of 5 with this one.
GUIDANCE_SETS = {
    "medium": (0.0, 0.1, 0.5, 1.0, 2.0),
    "large": (0.0, 0.1, 0.5, 1.0, 2.0),
    "giant": (0.0, 0.1, 0.5, 1.0, 2.0),
}


#: Tokens of a PointMaze plan; `train --horizon H` makes each token H / PLAN_TOKENS frames.
PLAN_TOKENS = 10


def guidance_set(maze: str) -> tuple[float, ...]:
    """The guidance levels a node expansion spreads its best-of-N candidates over."""
    return GUIDANCE_SETS.get(maze, GUIDANCE_SETS["medium"])
#: The paper's per-edge limits of the Preplan graph build (appendix C): (iterations, concatenations).
EDGE_LIMITS = {"medium": (20, 2), "large": (20, 2), "giant": (10, 1)}


class PointMazeFamily:
    name = "pointmaze"
    reference = "physical minimum"
    planners = ("oracle", "replan", "df", "mctd", "mctd-replan", "online", "distributed", "preplan")
    plan_default = "distributed"
    eval_default = "oracle"
    options = (
        WorldOption("--compare", "compare", "PointMaze: also report the estimate against the env map (evaluator's "
                    "view; the file does not depend on it)", commands=("knowledge",)),
    )
    dataset_on_demand = True            # a stitch dataset takes about 3 min on 2 cores

    def worlds(self) -> tuple[str, ...]:
        return tuple(PREFIX + m for m in MAZES)

    def resolve(self, name: str) -> str | None:
        return world_named(name, self.worlds(), ("-stitch-v0", "-v0"))

    def load(self, world: str, settings: PlannerSettings, options: Mapping[str, Any]) -> Setup:
        maze = world.removeprefix(PREFIX)
        w = load_world(maze)
        # what the planner knows first: a bad knowledge file fails before a model is read
        knowledge = load_knowledge(w, settings.knowledge, settings.knowledge_file)
        model = load_model(maze, settings.checkpoint)
        # a run that ends short (the point pinned on a wall corner a plan cut) searches again from where it
        # stopped; the paper's agent executes its one plan
        defaults = PlannerDefaults(guidance=guidance_set(maze), edge_limits=EDGE_LIMITS[maze],
                                   retry=not knowledge.paper_agent)
        return Setup(self, world, w, model, knowledge, defaults, server=partial(load_server, maze, settings.checkpoint))

    def items(self, setup: Setup, spec: ItemSpec) -> list[Query]:
        return queries_of(setup.world, spec)

    def label(self, item: Query) -> str:
        return item.label

    def episode(self, setup: Setup, item: Query, seed: int, *, max_steps: int | None, noisy: bool) -> MazeEpisode:
        return MazeEpisode(setup.world, item, max_steps=max_steps or MAX_EPISODE_STEPS, noisy=noisy, seed=seed)

    def physical_min(self, setup: Setup, episode: MazeEpisode) -> int:
        w = setup.world
        return w.geometry.physical_min_steps(episode.start_xy, episode.goal_xy, w.goal_tolerance)

    def plan_checks(self, setup: Setup, episode: MazeEpisode) -> dict:
        """How many of the executed plans have a step through a wall block of the env map (the evaluator's
        view: a raw plan the paper's agent executes can go through one; a shortcut through the data's free
        space can cut a block's corner, 17 of 302 giant `mctd-replan` plans, docs/results.md)."""
        g = setup.world.geometry
        walled = sum(bool(g.segment_hits_wall(p[:-1, :2], p[1:, :2]).any()) for p in episode.plans if len(p) > 1)
        return {"executed_plans": len(episode.plans), "plans_through_walls": int(walled)}

    def endpoints(self, episode: MazeEpisode):
        return episode.start_xy, episode.goal_xy

    def waypoints(self, setup: Setup) -> np.ndarray:
        return load_waypoints(setup.world.name)

    def planner(self, name: str, setup: Setup, settings: PlannerSettings) -> Planner | None:
        return OraclePlanner() if name == "oracle" else None

    def record(self, setup: Setup, episode: MazeEpisode) -> dict:
        return {"plan": [p.tolist() for p in episode.plans], "executed": [list(map(float, xy)) for xy in episode.path]}

    def draw(self, path: Path, setup: Setup, run: Run, planner: Planner, title: str) -> None:
        free = planner.knowledge.free if planner.knowledge is not None else None
        save_episode(path, run.episode, f"{title}\nknowledge {mode_label(run.result.knowledge)}", free=free,
                     trace=run.trace)


    # ---- offline files --------------------------------------------------------------------------------
    def files_name(self, world: str) -> str:
        return maze_of(world)

    def dataset_path(self, world: str) -> Path:
        return ds.default_dataset_path(maze_of(world))

    def make_dataset(self, world: str, train: Path, request: DatasetRequest, progress: Progress) -> str:
        return ds.make_stitch(load_world(maze_of(world)), train, request, progress)

    def dataset_stats(self, world: str, path: Path) -> dict:
        w = load_world(maze_of(world))
        data = dataset_file.load_dataset(path, w.name)
        ds.check_positions(w, data, path)
        return ds.dataset_stats(w, data)

    def training_set(self, world: str, dataset: Path | None, out: Path | None, d_model: int, layers: int,
                     options: Mapping[str, Any], note: Callable[[str], None]) -> TrainingSet:
        w = load_world(maze_of(world))
        horizon = options.get("horizon") or PLAN_TOKENS * NetConfig.frame_stack
        if horizon % PLAN_TOKENS:
            raise UserError(f"--horizon must be a multiple of {PLAN_TOKENS} (a PointMaze plan's tokens), got {horizon}")
        path = dataset or ds.default_dataset_path(w.name)
        data = {}
        for split, p in (("train", path), ("val", val_path(path))):
            d = dataset_file.load_dataset(p, w.name)
            ds.check_positions(w, d, p)
            data[split] = ds.episodes_of(d)
            if data[split].shape[1] <= horizon:
                raise UserError(f"dataset file {p} holds episodes of {data[split].shape[1]} steps, too short for "
                                f"plans of {horizon} (a DataStitch dataset is longer: `cmctd-cluster datastitch`)")
        net_config = NetConfig(d_model=d_model, layers=layers, extent=grid_extent(data["train"]),
                               frame_stack=horizon // PLAN_TOKENS, plan_tokens=PLAN_TOKENS)
        if horizon == PLAN_TOKENS * NetConfig.frame_stack:
            return TrainingSet(w.name, data, net_config, f"--env {world}", shipped_checkpoint(w.name))
        # a longer plan keeps its tokens, each of more frames (the cost of a step stays that of the shipped
        # model's); not the shipped kind, so written apart by default
        return TrainingSet(w.name, data, net_config, f"--env {world} --horizon {horizon}", None,
                           info={"dataset": Path(path).name}, out_name=f"{w.name}-h{horizon}")

    def make_knowledge(self, world: str, dataset: Path | None, out: Path | None, options: Mapping[str, Any]) -> dict:
        maze = maze_of(world)
        out = output_file(out or knowledge_file.default_path(maze))
        path = dataset or ds.default_dataset_path(maze)
        if not Path(path).is_file():
            raise UserError(f"no dataset {path}; generate it with `cmctd-cluster dataset --env {world}`")
        data = dataset_file.load_dataset(path, maze)
        summary = knowledge_file.estimate_to_file(
            out, maze, Path(path).name.removesuffix(".npz"), ds.episodes_of(data),
            knowledge_file.fingerprint(np.asarray(data["observations"], dtype=np.float32)))
        if options.get("compare"):
            summary["against_map"] = occupancy.compare_with_map(load_world(maze), knowledge_file.read(out, maze).free)
        return summary

    def make_waypoints(self, world: str, dataset: Path | None, out: Path | None, count: int | None, seed: int) -> str:
        w = load_world(maze_of(world))
        out = output_file(out or waypoints_path(w.name))
        path = dataset or ds.default_dataset_path(w.name)
        data = dataset_file.load_dataset(path, w.name)
        ds.check_positions(w, data, path)
        k = count or WAYPOINT_COUNTS[w.name]
        points = compute_waypoints(data["observations"], k, seed)
        save_waypoints(out, w.name, points, f"k-means (k={k}, seed {seed}) of {path.name}")
        free = w.geometry.wall_clearance(points)          # the evaluator's check of the data's points (the map)
        return f"{w.name}: {k} waypoints, min wall clearance {free.min():.2f}; wrote {out}"

    def controller_task(self, world: str, dataset: Path | None, options: Mapping[str, Any]):
        raise UserError(f"{world} has no learned controller: the point mass follows its plan directly")


FAMILY = PointMazeFamily()


def maze_of(world: str) -> str:
    """The maze of a PointMaze world's short name ('pointmaze-giant' -> 'giant'), as its files record it."""
    return world.removeprefix(PREFIX)
