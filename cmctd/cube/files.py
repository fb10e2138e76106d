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
from cmctd.planning.goal_controller import GoalController, load_controller
from cmctd.cube.knowledge import CubeKnowledge
from cmctd.errors import UserError
from cmctd.diffusion.model import PlannerModel, load_checkpoint, shipped_checkpoint

#: Candidates per replanning round of the `replan` baseline (two per level of the guidance set).
REPLAN_SAMPLES = 6
#: The move planner's name (its checkpoint `cube-moves.pt`), and the one-cube world whose controller
#: executes its moves cube-wise (cube-single's, trained on single play data: on cube-triple tasks 1-5 x
#: seeds 0-1 it tracked the move planner's plans to 8 of 10 successes, a one-cube controller trained on
#: every cube's share of the triple play data to 5 of 10).
MOVES = "cube-moves"
ONE_CUBE = "cube-single"


@dataclass(frozen=True)
class CubeSetup:
    """A cube env's learned files, loaded: planner model, what it knows, and the controller."""

    world: CubeWorld
    model: PlannerModel
    knowledge: CubeKnowledge
    controller: GoalController


def load_cube_setup(env: str, checkpoint: Path | None = None, controller: Path | None = None,
                    hold: bool = True, plan_cache: bool = True, moves: bool = True) -> CubeSetup:
    """The env's planner, knowledge (`hold`: sample under the hold rule; `plan_cache`: searches reuse
    solved moves) and controller. With `moves` (the default) the planner is the move planner, shared by
    every cube world, searched move by move (`cmctd.cube.moves`), and the controller cube-single's,
    applied cube-wise; else the world's own planner of whole configurations and its controller."""
    world = load_cube_world(env)
    built = cache_dir() / "checkpoints"
    if moves:
        return _move_setup(world, built, checkpoint, controller, hold, plan_cache)
    model_path = find_artifact(checkpoint, built / f"{world.name}.pt", shipped_checkpoint(world.name),
                               f"no planner for {world.name}: train one with `cmctd-cluster train --env {world.name}`")
    model = load_checkpoint(model_path, world.name)
    if model.config.state_dim != world.state_dim:
        raise UserError(f"checkpoint {model_path} plans {model.config.state_dim} numbers per state, "
                        f"{world.name} has {world.state_dim}; it is not a {world.name} planner")
    return CubeSetup(world, model, CubeKnowledge.from_model(world, model, hold, plan_cache),
                     _controller(world, controller, built))


def _controller(world: CubeWorld, path: Path | None, built: Path) -> GoalController:
    """`world`'s controller: the one named, else the one built under `built`, else the shipped one."""
    found = find_artifact(path, built / f"{world.name}-controller.pt", shipped_checkpoint(f"{world.name}-controller"),
                          f"no controller for {world.name}: train one with "
                          f"`cmctd-cluster train-controller --env {world.name}`")
    return load_controller(found, world)


def _move_setup(world: CubeWorld, built: Path, checkpoint: Path | None, controller: Path | None, hold: bool,
                plan_cache: bool) -> CubeSetup:
    model_path = find_artifact(checkpoint, built / f"{MOVES}.pt", shipped_checkpoint(MOVES),
                               f"no move planner: train one with `cmctd-cluster train --env cube-triple --moves`")
    model = load_checkpoint(model_path)
    if model.maze != MOVES or "workspace" not in model.info:
        raise UserError(f"checkpoint {model_path} is a {model.maze!r} planner, not the move planner "
                        f"({MOVES}); train one with `cmctd-cluster train --env cube-triple --moves`, or "
                        f"give --whole-plans to use a world's own planner")
    return CubeSetup(world, model, CubeKnowledge.from_model(world, model, hold, plan_cache),
                     _controller(load_cube_world(ONE_CUBE), controller, built))
