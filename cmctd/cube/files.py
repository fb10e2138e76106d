"""A cube world's learned files, loaded: all three trained on the env's play dataset, the Diffusion
Forcing planner (`cmctd-cluster train --env ENV`), the controller that tracks its plans
(`cmctd-cluster train-controller --env ENV`), and what the planner learned of the world beside the
network (`CubeKnowledge`, from the planner checkpoint). Each is the file a user named, else the one
built under `$CMCTD_HOME/checkpoints`, else the one shipped with the package."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cmctd.artifacts import cache_dir, find_artifact
from cmctd.cube.world import CubeWorld, load_cube_world
from cmctd.cube.controller import CubeController, load_controller
from cmctd.cube.knowledge import CubeKnowledge
from cmctd.errors import UserError
from cmctd.diffusion.model import PlannerModel, load_checkpoint, shipped_checkpoint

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
                    hold: bool = True, plan_cache: bool = True) -> CubeSetup:
    """The env's planner, knowledge (`hold`: sample under the hold rule; `plan_cache`: searches reuse
    solved moves) and controller."""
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
    return CubeSetup(world, model, CubeKnowledge.from_model(world, model, hold, plan_cache),
                     load_controller(control_path, world))
