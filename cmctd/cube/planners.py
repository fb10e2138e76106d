"""The cube planners `cmctd-cluster eval --env` / `plan --env` accept, and what they are built from.

A cube planner needs three learned files, all trained on the env's play dataset: the Diffusion Forcing
planner (`cmctd-cluster train --env ENV`), the controller that tracks its plans
(`cmctd-cluster train-controller --env ENV`), and what the planner learned of the world beside the
network (`CubeKnowledge`, from the planner checkpoint). Each is the file a user named, else the one
built under `$CMCTD_HOME/checkpoints`, else the one shipped with the package.

Planners: `online` (the Online Composer: the search tree of `cmctd.search.tree` over the object-wise objective,
with the plan cache of `cmctd.cube.plan_cache` unless `PlannerSettings.plan_cache` is off; a run that ends
short of the goal searches again from where it stopped while the step limit allows),
`replan` (MCTD-Replan-style closed loop: best-of-N over the
guidance set, replanned every `execute` steps) and `df` (Diffusion Forcing with guidance 2: one guided
plan at a time, executed whole, then the next).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cmctd.artifacts import find_artifact
from cmctd.cube.world import CubeWorld, load_cube_world
from cmctd.cube.controller import CubeController, load_controller
from cmctd.cube.episode import STEP_LIMITS
from cmctd.cube.knowledge import CUBE_GUIDANCE, CubeKnowledge
from cmctd.artifacts import cache_dir
from cmctd.errors import UserError
from cmctd.diffusion.model import PlannerModel, load_checkpoint, shipped_checkpoint
from cmctd.diffusion.model_server import ModelServer
from cmctd.planning.online import OnlineComposer
from cmctd.planning.planner import Planner
from cmctd.planning.registry import PlannerSettings
from cmctd.planning.replan import ReplanPlanner
from cmctd.search.tree import SearchSpec

CUBE_PLANNERS = ("online", "replan", "df")
#: OGBench's success radius: every cube within this many metres of its goal.
CUBE_TOLERANCE = 0.04
#: Guidance of the Diffusion Forcing baseline (the paper's).
DF_GUIDANCE = 2.0
#: Candidates per replanning round of the `replan` baseline (two per level of the guidance set).
REPLAN_SAMPLES = 6


@dataclass(frozen=True)
class CubeSetup:
    """A cube env's learned files, loaded: planner model, what it knows, and the controller."""

    world: CubeWorld
    model: PlannerModel
    knowledge: CubeKnowledge
    controller: CubeController


def load_cube_setup(env: str, checkpoint: Path | None = None, controller: Path | None = None,
                    hold: bool = True) -> CubeSetup:
    """The env's planner, knowledge (`hold`: sample under the hold rule) and controller."""
    world = load_cube_world(env)
    built = cache_dir() / "checkpoints"
    model_path = find_artifact(checkpoint, built / f"{world.name}.pt", shipped_checkpoint(world.name),
                               f"no planner for {world.name}: train one with `cmctd-cluster train --env {world.name}`")
    model = load_checkpoint(model_path, world.name)
    if model.config.state_dim != world.state_dim:
        raise UserError(f"checkpoint {model_path} plans {model.config.state_dim} numbers per state, "
                        f"{world.name} has {world.state_dim}; it is not a {world.name} planner")
    control_path = find_artifact(controller, built / f"{world.name}-controller.pt",
                                 shipped_checkpoint(f"{world.name}-controller"),
                                 f"no controller for {world.name}: train one with "
                                 f"`cmctd-cluster train-controller --env {world.name}`")
    return CubeSetup(world, model, CubeKnowledge.from_model(world, model, hold), load_controller(control_path, world))


def cube_search_spec(world: CubeWorld, s: PlannerSettings) -> SearchSpec:
    """The Online Composer's spec on a cube env (the target is set per task): the object-wise guidance
    set, OGBench's success radius, the task's step limit as the full horizon."""
    levels = (s.fixed_guidance,) if s.fixed_guidance is not None else tuple(s.guidance_set or CUBE_GUIDANCE)
    return SearchSpec(target=(0.0,) * (3 * world.cubes), guidance=levels, tolerance=CUBE_TOLERANCE,
                      budget=s.budget, max_concat=s.max_concat, full_horizon=STEP_LIMITS[world.cubes],
                      samples=s.samples or 50, ddim_steps=s.ddim_steps, fast_replanning=s.fast_replanning,
                      progress="straight", plan_cache=s.plan_cache, bounded=True)


class DiffusionForcingPlanner(ReplanPlanner):
    """One guided plan at a time, executed whole: the replanning loop with one sample and no early replan."""

    name = "df"


def make_cube_planner(name: str, setup: CubeSetup, s: PlannerSettings) -> Planner:
    if name not in CUBE_PLANNERS:
        raise UserError(f"unknown cube planner {name!r}; choose one of: {', '.join(CUBE_PLANNERS)}")
    if name == "online":
        return OnlineComposer(ModelServer(setup.model), cube_search_spec(setup.world, s), setup.knowledge,
                              shortcut=False, retry=True)
    if name == "replan":
        return ReplanPlanner(setup.model, setup.knowledge, samples=s.samples or REPLAN_SAMPLES, steps=s.ddim_steps,
                             execute=s.execute, scales=tuple(s.guidance_set or CUBE_GUIDANCE), shortcut=False,
                             tolerance=CUBE_TOLERANCE)
    return DiffusionForcingPlanner(setup.model, setup.knowledge, samples=1, steps=s.ddim_steps,
                                   execute=setup.model.horizon, scales=(DF_GUIDANCE,), shortcut=False,
                                   tolerance=CUBE_TOLERANCE)
