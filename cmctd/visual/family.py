"""The Visual PointMaze family record: PointMaze's medium and large mazes seen as 64x64 frames (navigate
data), planned over the vision checkpoint's states (estimated position + latent); its planners' defaults
and the hooks shared code calls (`cmctd.planning.family.Family`)."""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from cmctd.errors import UserError
from cmctd.planning.episode import MAX_EPISODE_STEPS
from cmctd.planning.evaluation import Run
from cmctd.planning.family import ItemSpec, PlannerDefaults, Setup, WorldOption
from cmctd.planning.planner import Planner
from cmctd.planning.registry import PlannerSettings
from cmctd.pointmaze.family import EDGE_LIMITS
from cmctd.pointmaze.world import Query, queries_of
from cmctd.visual.episode import VisualEpisode
from cmctd.visual.files import load_visual_server, load_visual_setup, load_visual_waypoints
from cmctd.visual.plotting import save_visual_episode
from cmctd.visual.world import VISUAL_ENVS

#: The paper's guidance set for the visual maze (appendix C), for every planner.
VISUAL_GUIDANCE = (0.0, 0.1, 0.5, 1.0, 2.0)
#: Candidates per round of the `replan` baseline (two per level of the guidance set).
REPLAN_SAMPLES = 10


class VisualFamily:
    name = "visual"
    planners = ("online", "distributed", "preplan", "replan")
    plan_default = "online"
    eval_default = "online"
    options = (
        WorldOption("--vision", "vision", "visual worlds: vision checkpoint (default: the one train-vision wrote, "
                    "else the shipped one)", path=True, commands=("plan", "eval", "build-graph")),
        WorldOption("--learned-speed", "learned_speed", "visual worlds, ablation: execute the inverse dynamics' "
                    "actions as they come (default: their direction at top speed while the plan's target is a "
                    "full reach ahead)"),
    )

    def worlds(self) -> tuple[str, ...]:
        return VISUAL_ENVS

    def resolve(self, name: str) -> str | None:
        for env in VISUAL_ENVS:
            if name in (env, f"{env}-navigate-v0", f"{env}-v0"):
                return env
        return None

    def load(self, world: str, settings: PlannerSettings, options: Mapping[str, Any]) -> Setup:
        if settings.knowledge != "data":
            raise UserError(f"--knowledge {settings.knowledge} is for PointMaze; a visual env's planner knows what "
                            f"its estimator read off the dataset's frames (data)")
        v = load_visual_setup(world, settings.checkpoint, options.get("vision"), settings.knowledge_file)
        defaults = PlannerDefaults(guidance=VISUAL_GUIDANCE, shortcut=False, retry=True, replan_samples=REPLAN_SAMPLES,
                                   edge_limits=EDGE_LIMITS[v.world.maze])
        about = {"planner_checkpoint": v.model.content_hash, "vision_checkpoint": v.vision.content_hash,
                 "knowledge_detail": v.knowledge.describe()}
        return Setup(self, world, v.world, v.model, v.knowledge, defaults,
                     server=partial(load_visual_server, world, v.files), about=about,
                     extras={"vision": v.vision, "files": v.files, "full_speed": not options.get("learned_speed")})

    def items(self, setup: Setup, spec: ItemSpec) -> list[Query]:
        if spec.noisy:
            raise UserError("--noisy is not supported for visual envs (the paper's protocol: no start/goal noise)")
        return queries_of(setup.world.world, spec)

    def label(self, item: Query) -> str:
        return item.label

    def episode(self, setup: Setup, item: Query, seed: int, *, max_steps: int | None, noisy: bool) -> VisualEpisode:
        return VisualEpisode(setup.world, item, setup.extras["vision"], max_steps=max_steps or MAX_EPISODE_STEPS,
                             seed=seed, full_speed=setup.extras["full_speed"])

    def physical_min(self, setup: Setup, episode: VisualEpisode) -> int:
        maze = setup.world.world
        return maze.geometry.physical_min_steps(episode.start_xy, episode.goal_xy, maze.goal_tolerance)

    def endpoints(self, episode: VisualEpisode):
        return episode.start_xy, episode.goal_xy

    def waypoints(self, setup: Setup) -> np.ndarray:
        return load_visual_waypoints(setup.world, setup.extras["vision"], setup.extras["files"].knowledge)

    def planner(self, name: str, setup: Setup, settings: PlannerSettings) -> Planner | None:
        return None

    def record(self, setup: Setup, episode: VisualEpisode) -> dict:
        return {"plan": [p.tolist() for p in episode.plans], "executed": np.asarray(episode.path).tolist(),
                "executed_estimated": np.asarray(episode.states)[:, :2].tolist()}

    def draw(self, path: Path, setup: Setup, run: Run, planner: Planner, title: str) -> None:
        save_visual_episode(path, run.episode, title, free=setup.knowledge.positions.free, trace=run.trace)


FAMILY = VisualFamily()
