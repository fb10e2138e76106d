"""The AntMaze family record: OGBench's ant in the medium / large / giant mazes (navigate and stitch
data), its controller and the hooks shared code calls (`cmctd.planning.family.Family`).

The diffusion planners (Online, Distributed, Preplan, Replan) are PointMaze's, over the ant's xy: the
planner is trained on the stitch data's xy, the data knowledge (free space, speed) and the waypoints are
estimated from the same positions (PointMaze's estimator and file formats), and the learned controller
tracks each plan with a subgoal 10 steps ahead (`cmctd.antmaze.episode`). Beside them, the privileged
checks of `cmctd.antmaze.oracle`: `oracle`, the BFS cell path tracked by the controller; `expert`, the
scripted expert. World names: `antmaze-M` with OGBench's suffixes; a dataset command
names its kind (`antmaze-M-stitch-v0`, `antmaze-M-navigate-v0`; plain `antmaze-M` is the stitch data,
the planners' training data).
"""

from __future__ import annotations

from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from cmctd.antmaze import data as ant_data
from cmctd.antmaze.controller import controller_task
from cmctd.antmaze.data import plan_episodes
from cmctd.antmaze.episode import PACE, AntEpisode
from cmctd.antmaze.oracle import CellPathPlanner, ExpertPlanner, reference_steps
from cmctd.antmaze.world import ANT_ENVS, AntWorld, load_ant_world
from cmctd.artifacts import cache_dir, find_artifact, output_file, val_path
from cmctd.diffusion.model import load_model, shipped_checkpoint
from cmctd.diffusion.model_server import load_server
from cmctd.diffusion.network import NetConfig, grid_extent
from cmctd.errors import UserError
from cmctd.planning.data_parts import part_sizes
from cmctd.planning.episode import MAX_EPISODE_STEPS
from cmctd.planning.family import (ControllerTask, DatasetRequest, ItemSpec, PlannerDefaults, Progress, Setup,
                                   TrainingSet, WorldOption)
from cmctd.planning.goal_controller import GoalController, load_controller
from cmctd.planning.planner import Planner
from cmctd.planning.run import Run
from cmctd.planning.settings import PlannerSettings
from cmctd.pointmaze import knowledge_file
from cmctd.pointmaze.family import EDGE_LIMITS, GUIDANCE_SETS as POINTMAZE_GUIDANCE
from cmctd.pointmaze.knowledge_file import load_knowledge
from cmctd.pointmaze.plotting import save_episode
from cmctd.pointmaze.world import Query, queries_of
from cmctd.search.knowledge import GOAL_TOLERANCE, mode_label
from cmctd.search.waypoints import WAYPOINT_COUNTS, compute_waypoints, load_waypoints, save_waypoints, waypoints_path

#: The guidance set of every ant planner: PointMaze's (the paper's {0, 1, ..., 5} is in MCTD's guidance
#: units, not ours).
GUIDANCE = POINTMAZE_GUIDANCE["medium"]
#: How far inside the data's safe free space an executed shortcut keeps where it can (metres): the ant's
#: legs reach past the torso positions the data holds. Medium, Online / Preplan, tasks 1-5 x seeds 0-2:
#: 0 gave 1.13 / 1.20 x the expert's steps, 0.5 gave 0.99 / 1.00, 0.75 1.05 / 1.01 (docs/antmaze.md).
SHORTCUT_CLEARANCE = 0.5
#: The privileged checks (they read the map), beside the diffusion planners.
PRIVILEGED = ("oracle", "expert")
SUFFIXES = {"-stitch-v0": "stitch", "-navigate-v0": "navigate", "-stitch": "stitch", "-navigate": "navigate",
            "-v0": "stitch", "": "stitch"}


def split_name(world: str) -> tuple[str, str]:
    """('antmaze-giant', 'navigate') of a resolved world name ('antmaze-giant-navigate')."""
    for kind in ant_data.KINDS:
        if world.endswith("-" + kind):
            return world.removesuffix("-" + kind), kind
    return world, "stitch"


def missing_controller(ant: AntWorld) -> str:
    return (f"no controller for {ant.name}: train one with `cmctd-cluster train-controller --env {ant.name}` "
            f"(it needs `cmctd-cluster dataset --env {ant.name}-navigate-v0`)")


def load_ant_controller(ant: AntWorld, path: Path | None) -> GoalController:
    """`ant`'s controller: the one named, else the one `train-controller` built, else the shipped one."""
    name = f"{ant.name}-controller"
    found = find_artifact(path, cache_dir() / "checkpoints" / f"{name}.pt", shipped_checkpoint(name),
                          missing_controller(ant))
    return load_controller(found, ant)


class AntMazeFamily:
    name = "antmaze"
    reference = "the expert's steps"
    planners = ("oracle", "expert", "replan", "online", "distributed", "preplan")
    plan_default = "distributed"
    eval_default = "oracle"
    options = (
        WorldOption("--ant-controller", "ant_controller", "AntMaze: controller checkpoint (default: the one "
                    "train-controller wrote, else the shipped one)", path=True),
        WorldOption("--navigate-only", "navigate_only", "ant mazes: train the controller on the navigate data "
                    "alone, as the paper (default: navigate and stitch; docs/antmaze.md measures both)",
                    commands=("train-controller",)),
        WorldOption("--stitch-dataset", "stitch_dataset", "ant mazes: the stitch .npz the controller trains on "
                    "beside the navigate one (default: the cache's)", path=True, commands=("train-controller",)),
    )
    dataset_on_demand = False           # ~7 min per dataset on 2 cores: made on request only

    def worlds(self) -> tuple[str, ...]:
        return ANT_ENVS

    def resolve(self, name: str) -> str | None:
        for world in ANT_ENVS:
            for suffix, kind in SUFFIXES.items():
                if name == world + suffix:
                    return world if suffix in ("", "-v0") else f"{world}-{kind}"
        return None

    def load(self, world: str, settings: PlannerSettings, options: Mapping[str, Any]) -> Setup:
        """The controller, and the planner with its knowledge when a checkpoint is named or shipped (the
        privileged checks run without them; the diffusion planners say what is missing)."""
        ant = load_ant_world(split_name(world)[0])
        try:
            controller = load_ant_controller(ant, options.get("ant_controller"))
        except UserError:
            if options.get("ant_controller") is not None:
                raise
            controller = None                   # the expert walks without one; planners that need it say so
        model = knowledge = server = None
        if settings.checkpoint is not None or shipped_checkpoint(ant.name).is_file():
            knowledge = replace(load_knowledge(ant.world, settings.knowledge, settings.knowledge_file,
                                               dataset=ant_data.record_name(ant, "stitch")),
                                clearance=SHORTCUT_CLEARANCE, pace=PACE)
            model = load_model(ant.name, settings.checkpoint)
            server = partial(load_server, ant.name, settings.checkpoint)
        defaults = PlannerDefaults(guidance=GUIDANCE, tolerance=GOAL_TOLERANCE, retry=True,
                                   edge_limits=EDGE_LIMITS[ant.maze])
        about = {"controller": controller.content_hash if controller else None}
        return Setup(self, ant.name, ant, model, knowledge, defaults, server=server, about=about,
                     extras={"controller": controller})

    def items(self, setup: Setup, spec: ItemSpec) -> list[Query]:
        return queries_of(setup.world.world, spec)

    def label(self, item: Query) -> str:
        return item.label

    def episode(self, setup: Setup, item: Query, seed: int, *, max_steps: int | None, noisy: bool) -> AntEpisode:
        return AntEpisode(setup.world, item, setup.extras["controller"], max_steps=max_steps or MAX_EPISODE_STEPS,
                          noisy=noisy, seed=seed)

    def physical_min(self, setup: Setup, episode: AntEpisode) -> int:
        """The noise-free expert's steps from the same reset (`reference_steps`)."""
        return reference_steps(episode)

    def plan_checks(self, setup: Setup, episode: AntEpisode) -> dict:
        return {}                       # the evaluator checks the executed plans of PointMaze only

    def endpoints(self, episode: AntEpisode):
        return episode.start_xy, episode.goal_xy

    def waypoints(self, setup: Setup) -> np.ndarray:
        return load_waypoints(setup.name, remedy=f"cmctd-cluster waypoints --env {setup.name}")

    def planner(self, name: str, setup: Setup, settings: PlannerSettings) -> Planner | None:
        if name != "expert" and setup.extras["controller"] is None:
            raise UserError(missing_controller(setup.world))
        if name in PRIVILEGED:
            return {"oracle": CellPathPlanner, "expert": ExpertPlanner}[name]()
        if setup.model is None:
            raise UserError(f"no diffusion planner for {setup.name}: train one with `cmctd-cluster train --env "
                            f"{setup.name}` and name it with --checkpoint FILE")
        return None

    def record(self, setup: Setup, episode: AntEpisode) -> dict:
        return {"plan": [p.tolist() for p in episode.plans], "executed": [list(map(float, xy)) for xy in episode.path],
                "flipped": episode.flipped}

    def draw(self, path: Path, setup: Setup, run: Run, planner: Planner, title: str) -> None:
        if planner.name in PRIVILEGED:
            save_episode(path, run.episode, f"{title}\n{planner.name}: privileged (reads the map)")
            return
        free = planner.knowledge.free if planner.knowledge is not None else None
        save_episode(path, run.episode, f"{title}\nknowledge {mode_label(run.result.knowledge)}", free=free,
                     trace=run.trace)

    # ---- offline files --------------------------------------------------------------------------------
    @staticmethod
    def _ant_and_kind(world: str) -> tuple[AntWorld, str]:
        name, kind = split_name(world)
        return load_ant_world(name), kind

    @staticmethod
    def _splits(ant: AntWorld, kind: str, dataset: Path | None) -> tuple[tuple[str, Path], ...]:
        path = Path(dataset) if dataset is not None else ant_data.default_path(ant, kind)
        return ("train", path), ("val", val_path(path))

    def files_name(self, world: str) -> str:
        return world

    def dataset_path(self, world: str) -> Path:
        name, kind = split_name(world)
        return ant_data.default_path(load_ant_world(name), kind)

    def make_dataset(self, world: str, train: Path, request: DatasetRequest, progress: Progress) -> str:
        name, kind = split_name(world)
        ant = load_ant_world(name)
        episodes, val_episodes, workers = part_sizes(request, ant_data.sizes(ant, kind)[0])
        ant_data.generate_ant(ant, kind, train, episodes, val_episodes, request.seed, workers,
                              progress=progress(f"{ant.name} {kind}", episodes + val_episodes))
        return f"{episodes} + {val_episodes} {kind} episodes of {ant_data.sizes(ant, kind)[1]} steps, {workers} processes"

    def dataset_stats(self, world: str, path: Path) -> dict:
        name, kind = split_name(world)
        ant = load_ant_world(name)
        return ant_data.ant_stats(ant, kind, ant_data.load_ant(path, ant, kind))

    def training_set(self, world: str, dataset: Path | None, out: Path | None, d_model: int, layers: int,
                     options: Mapping[str, Any], note: Callable[[str], None]) -> TrainingSet:
        """The ant's xy along the episodes of the world's dataset (stitch unless the name says navigate),
        as PointMaze's positions: plans of 100 steps."""
        if options.get("horizon") is not None:
            raise UserError("--horizon is for cube and visual worlds; AntMaze plans are 100 steps")
        ant, kind = self._ant_and_kind(world)
        data = {split: plan_episodes(ant, kind, p) for split, p in self._splits(ant, kind, dataset)}
        net_config = NetConfig(d_model=d_model, layers=layers, extent=grid_extent(data["train"]))
        return TrainingSet(ant.name, data, net_config, f"--env {world}", shipped_checkpoint(ant.name))

    def make_knowledge(self, world: str, dataset: Path | None, out: Path | None, options: Mapping[str, Any]) -> dict:
        """The data knowledge of the stitch data's xy (PointMaze's estimator and file)."""
        ant, kind = self._ant_and_kind(world)
        out = output_file(out or knowledge_file.default_path(ant.name))
        (_, path), _ = self._splits(ant, kind, dataset)
        positions = plan_episodes(ant, kind, path)
        return knowledge_file.estimate_to_file(out, ant.name, path.name.removesuffix(".npz"), positions,
                                               knowledge_file.fingerprint(positions))

    def make_waypoints(self, world: str, dataset: Path | None, out: Path | None, count: int | None, seed: int) -> str:
        """k-means waypoints of the stitch data's xy, as PointMaze's (10 / 30 / 70)."""
        ant, kind = self._ant_and_kind(world)
        out = output_file(out or waypoints_path(ant.name))
        (_, path), _ = self._splits(ant, kind, dataset)
        k = count or WAYPOINT_COUNTS[ant.maze]
        points = compute_waypoints(plan_episodes(ant, kind, path), k, seed)
        save_waypoints(out, ant.name, points, f"k-means (k={k}, seed {seed}) of {path.name}")
        free = ant.world.geometry.wall_clearance(points)    # the evaluator's check of the data's points (the map)
        return f"{ant.name}: {k} waypoints, min wall clearance {free.min():.2f}; wrote {out}"

    def controller_task(self, world: str, dataset: Path | None, options: Mapping[str, Any]) -> ControllerTask:
        return controller_task(load_ant_world(split_name(world)[0]), dataset,
                               navigate_only=bool(options.get("navigate_only")),
                               stitch_dataset=options.get("stitch_dataset"))


FAMILY = AntMazeFamily()
