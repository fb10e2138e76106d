"""The cube family record: OGBench's cube manipulation worlds (play data), their planners' defaults and
the hooks shared code calls (`cmctd.planning.family.Family`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from cmctd.cube.episode import STEP_LIMITS, TASKS, CubeEpisode, check_tasks
from cmctd.cube.files import CUBE_TOLERANCE, REPLAN_SAMPLES, load_cube_setup
from cmctd.cube.knowledge import CUBE_GUIDANCE
from cmctd.cube.plotting import save_cube_episode
from cmctd.cube.world import CUBE_ENVS
from cmctd.errors import UserError
from cmctd.planning.evaluation import Run
from cmctd.planning.family import ItemSpec, PlannerDefaults, Setup, WorldOption
from cmctd.planning.planner import Planner
from cmctd.planning.registry import PlannerSettings


class CubeFamily:
    name = "cube"
    planners = ("online", "replan", "df")
    plan_default = "online"
    eval_default = "online"
    options = (
        WorldOption("--controller", "controller", "cube worlds: controller checkpoint (default: the one "
                    "train-controller wrote, else the shipped one)", path=True),
        WorldOption("--no-plan-cache", "no_plan_cache", "cube worlds, ablation: sample every move instead of "
                    "reusing moves the search solved before"),
        WorldOption("--no-hold", "no_hold", "cube worlds, ablation: sample plans without drawing the effector "
                    "onto the cube it moves"),
    )

    def worlds(self) -> tuple[str, ...]:
        return CUBE_ENVS

    def resolve(self, name: str) -> str | None:
        for env in CUBE_ENVS:
            if name in (env, f"{env}-play-v0", f"{env}-v0"):
                return env
        return None

    def load(self, world: str, settings: PlannerSettings, options: Mapping[str, Any]) -> Setup:
        files = load_cube_setup(world, settings.checkpoint, options.get("controller"),
                                hold=not options.get("no_hold"), plan_cache=not options.get("no_plan_cache"))
        defaults = PlannerDefaults(guidance=CUBE_GUIDANCE, tolerance=CUBE_TOLERANCE, shortcut=False, retry=True,
                                   replan_samples=REPLAN_SAMPLES, horizon=STEP_LIMITS[files.world.cubes],
                                   progress="straight")
        about = {"planner_checkpoint": files.model.content_hash, "knowledge_detail": files.knowledge.describe()}
        return Setup(self, world, files.world, files.model, files.knowledge, defaults, about=about,
                     extras={"controller": files.controller})

    def items(self, setup: Setup, spec: ItemSpec) -> list[int]:
        for flag, given in (("--start-cell/--goal-cell", spec.start_cell or spec.goal_cell),
                            ("--random-pairs", spec.random_pairs), ("--noisy", spec.noisy)):
            if given:
                raise UserError(f"{flag} is for PointMaze; cube envs run OGBench's tasks 1-{TASKS} (--tasks)")
        return check_tasks(list(spec.tasks or range(1, TASKS + 1)))

    def label(self, item: int) -> str:
        return f"task{item}"

    def episode(self, setup: Setup, item: int, seed: int, *, max_steps: int | None, noisy: bool) -> CubeEpisode:
        return CubeEpisode(setup.world, item, setup.extras["controller"], max_steps=max_steps, seed=seed)

    def physical_min(self, setup: Setup, episode: CubeEpisode) -> int:
        return 0                        # no reference: the oracle's steps are not a physical minimum

    def endpoints(self, episode: CubeEpisode):
        return episode.start_state, episode.target

    def waypoints(self, setup: Setup) -> np.ndarray:
        raise UserError(f"{setup.name} has no waypoints (its planners: {', '.join(self.planners)})")

    def planner(self, name: str, setup: Setup, settings: PlannerSettings) -> Planner | None:
        return None

    def record(self, setup: Setup, episode: CubeEpisode) -> dict:
        return {"plan": [p.tolist() for p in episode.plans], "executed": np.asarray(episode.states).tolist()}

    def draw(self, path: Path, setup: Setup, run: Run, planner: Planner, title: str) -> None:
        save_cube_episode(path, run.episode, title)


FAMILY = CubeFamily()
