"""The PointMaze family record: OGBench's medium / large / giant mazes (stitch data), their planners'
defaults and the hooks shared code calls (`cmctd.planning.family.Family`)."""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from cmctd.diffusion.guidance import guidance_set
from cmctd.diffusion.model import load_model
from cmctd.diffusion.model_server import load_server
from cmctd.planning.episode import MAX_EPISODE_STEPS
from cmctd.planning.evaluation import Run
from cmctd.planning.family import ItemSpec, PlannerDefaults, Setup
from cmctd.planning.planner import Planner
from cmctd.planning.registry import PlannerSettings
from cmctd.pointmaze.episode import MazeEpisode
from cmctd.pointmaze.knowledge import mode_label
from cmctd.pointmaze.knowledge_file import load_knowledge
from cmctd.pointmaze.oracle import OraclePlanner
from cmctd.pointmaze.plotting import save_episode
from cmctd.pointmaze.world import MAZES, Query, load_world, queries_of
from cmctd.search.waypoints import load_waypoints

PREFIX = "pointmaze-"
#: The paper's per-edge limits of the Preplan graph build (appendix C): (iterations, concatenations).
EDGE_LIMITS = {"medium": (20, 2), "large": (20, 2), "giant": (10, 1)}


class PointMazeFamily:
    name = "pointmaze"
    planners = ("oracle", "replan", "online", "distributed", "preplan")
    plan_default = "distributed"
    eval_default = "oracle"
    options = ()

    def worlds(self) -> tuple[str, ...]:
        return tuple(PREFIX + m for m in MAZES)

    def resolve(self, name: str) -> str | None:
        for maze in MAZES:
            if name in (PREFIX + maze, f"{PREFIX}{maze}-stitch-v0", f"{PREFIX}{maze}-v0"):
                return PREFIX + maze
        return None

    def load(self, world: str, settings: PlannerSettings, options: Mapping[str, Any]) -> Setup:
        maze = world.removeprefix(PREFIX)
        w = load_world(maze)
        # what the planner knows first: a bad knowledge file fails before a model is read
        knowledge = load_knowledge(w, settings.knowledge, settings.knowledge_file)
        model = load_model(maze, settings.checkpoint)
        return Setup(self, world, w, model, knowledge, PlannerDefaults(guidance=guidance_set(maze), edge_limits=EDGE_LIMITS[maze]),
                     server=partial(load_server, maze, settings.checkpoint))

    def items(self, setup: Setup, spec: ItemSpec) -> list[Query]:
        return queries_of(setup.world, spec)

    def label(self, item: Query) -> str:
        return item.label

    def episode(self, setup: Setup, item: Query, seed: int, *, max_steps: int | None, noisy: bool) -> MazeEpisode:
        return MazeEpisode(setup.world, item, max_steps=max_steps or MAX_EPISODE_STEPS, noisy=noisy, seed=seed)

    def physical_min(self, setup: Setup, episode: MazeEpisode) -> int:
        w = setup.world
        return w.geometry.physical_min_steps(episode.start_xy, episode.goal_xy, w.goal_tolerance)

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


FAMILY = PointMazeFamily()


def maze_of(world: str) -> str:
    """The maze of a PointMaze world's short name ('pointmaze-giant' -> 'giant'), as its files record it."""
    return world.removeprefix(PREFIX)
