"""The AntMaze family record: OGBench's ant in the medium / large / giant mazes (navigate and stitch
data), its controller and the hooks shared code calls (`cmctd.planning.family.Family`).

Its planners so far are the privileged checks (`cmctd.antmaze.oracle`: `oracle`, the BFS cell path
tracked by the learned controller; `expert`, the scripted expert); the diffusion planners come with the
planner trained on the stitch data. World names: `antmaze-M` with OGBench's suffixes; a dataset command
names its kind (`antmaze-M-stitch-v0`, `antmaze-M-navigate-v0`; plain `antmaze-M` is the stitch data,
the planners' training data).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from cmctd.antmaze import data as ant_data
from cmctd.antmaze.episode import AntEpisode
from cmctd.antmaze.oracle import CellPathPlanner, ExpertPlanner, reference_steps
from cmctd.antmaze.world import ANT_ENVS, AntWorld, load_ant_world
from cmctd.artifacts import cache_dir, find_artifact
from cmctd.diffusion.model import shipped_checkpoint
from cmctd.errors import UserError
from cmctd.planning.data_parts import part_sizes
from cmctd.planning.episode import MAX_EPISODE_STEPS
from cmctd.planning.family import DatasetRequest, ItemSpec, PlannerDefaults, Progress, Setup, TrainingSet, WorldOption
from cmctd.planning.goal_controller import GoalController, load_controller
from cmctd.planning.planner import Planner
from cmctd.planning.run import Run
from cmctd.planning.settings import PlannerSettings
from cmctd.pointmaze.plotting import save_episode
from cmctd.pointmaze.world import Query, queries_of
from cmctd.search.knowledge import GOAL_TOLERANCE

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
    planners = ("oracle", "expert")
    plan_default = "oracle"
    eval_default = "oracle"
    options = (
        WorldOption("--ant-controller", "ant_controller", "AntMaze: controller checkpoint (default: the one "
                    "train-controller wrote, else the shipped one)", path=True),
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
        ant = load_ant_world(split_name(world)[0])
        try:
            controller = load_ant_controller(ant, options.get("ant_controller"))
        except UserError:
            if options.get("ant_controller") is not None:
                raise
            controller = None                   # the expert walks without one; planners that need it say so
        defaults = PlannerDefaults(guidance=(0.0,), tolerance=GOAL_TOLERANCE, shortcut=False, retry=True)
        return Setup(self, ant.name, ant, None, None, defaults,
                     about={"controller": controller.content_hash if controller else None},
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

    def endpoints(self, episode: AntEpisode):
        return episode.start_xy, episode.goal_xy

    def waypoints(self, setup: Setup) -> np.ndarray:
        raise UserError(f"{setup.name} has no waypoints yet (its planners: {', '.join(self.planners)})")

    def planner(self, name: str, setup: Setup, settings: PlannerSettings) -> Planner | None:
        if name != "expert" and setup.extras["controller"] is None:
            raise UserError(missing_controller(setup.world))
        return {"oracle": CellPathPlanner, "expert": ExpertPlanner}[name]()

    def record(self, setup: Setup, episode: AntEpisode) -> dict:
        return {"plan": [p.tolist() for p in episode.plans], "executed": [list(map(float, xy)) for xy in episode.path],
                "flipped": episode.flipped}

    def draw(self, path: Path, setup: Setup, run: Run, planner: Planner, title: str) -> None:
        save_episode(path, run.episode, f"{title}\n{planner.name}: privileged (reads the map)")

    # ---- offline files --------------------------------------------------------------------------------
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
        raise UserError(f"{world} has no diffusion planner yet; its controller trains with "
                        f"`cmctd-cluster train-controller --env {split_name(world)[0]}`")

    def make_knowledge(self, world: str, dataset: Path | None, out: Path | None, options: Mapping[str, Any]) -> dict:
        raise UserError(f"{world} has no knowledge file yet")

    def make_waypoints(self, world: str, dataset: Path | None, out: Path | None, count: int | None, seed: int) -> str:
        raise UserError(f"{world} has no waypoints yet")


FAMILY = AntMazeFamily()
