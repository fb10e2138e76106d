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
#: The move planner's name (its checkpoint `cube-moves.pt`) and the one-cube world whose controllers
#: execute its moves cube-wise: cube-single's own (trained on single play data) on the table, and the
#: stack controller (`cube-stack-controller.pt`: a cube-single controller in the arm's frame trained on
#: every cube's share of the triple play data, `STACK_CONTROLLER_COMMAND`) for the moves from or onto a
#: stack (`cmctd.cube.episode.stack_moves`). Alone, the stack controller built the four-cube stack
#: (quadruple task 5) in 7 of 10 runs against 2 of 10, and lost table moves cube-single's solves
#: (double 88 % against 100 %): docs/results.md.
MOVES = "cube-moves"
ONE_CUBE = "cube-single"
#: A cube-wise controller may also be a cube-double one trained on pairs (a cube and its nearest
#: neighbour, `CubeWorld.cube_view`): `train-controller --env cube-double --shares-of ...`.
PAIR = "cube-double"
STACK_CONTROLLER = "cube-stack-controller"
STACK_CONTROLLER_COMMAND = "cmctd-cluster train-controller --env cube-single --shares-of cube-triple --arm-frame"


@dataclass(frozen=True)
class CubeSetup:
    """A cube env's learned files, loaded: planner model, what it knows, and the controller."""

    world: CubeWorld
    model: PlannerModel
    knowledge: CubeKnowledge
    controller: GoalController
    stack_controller: GoalController | None = None     # the move search's, for moves from or onto a stack


def load_cube_setup(env: str, checkpoint: Path | None = None, controller: Path | None = None,
                    hold: bool = True, plan_cache: bool = False, moves: bool = True,
                    stack_controller: Path | str | None = None, place: bool = True) -> CubeSetup:
    """The env's planner, knowledge (`hold`: sample under the hold rule; `place`: moves under the place
    rule; `plan_cache`: searches reuse solved moves) and controller. With `moves` (the default) the planner is the move planner, shared by
    every cube world, searched move by move (`cmctd.cube.moves`), and the controllers cube-single's and
    the stack controller (`stack_controller`: a path, or "none" for cube-single's alone), applied
    cube-wise; else the world's own planner of whole configurations and its controller."""
    world = load_cube_world(env)
    built = cache_dir() / "checkpoints"
    if moves:
        return _move_setup(world, built, checkpoint, controller, hold, plan_cache, stack_controller, place)
    model_path = find_artifact(checkpoint, built / f"{world.name}.pt", shipped_checkpoint(world.name),
                               f"no planner for {world.name}: train one with `cmctd-cluster train --env {world.name}`")
    model = load_checkpoint(model_path, world.name)
    if model.config.state_dim != world.state_dim:
        raise UserError(f"checkpoint {model_path} plans {model.config.state_dim} numbers per state, "
                        f"{world.name} has {world.state_dim}; it is not a {world.name} planner")
    return CubeSetup(world, model, CubeKnowledge.from_model(world, model, hold, plan_cache),
                     _controller(world, controller, built))


def _controller(world: CubeWorld, path: Path | None, built: Path, name: str | None = None,
                command: str | None = None, cube_wise: bool = False) -> GoalController:
    """`world`'s controller `name` (default `WORLD-controller`): the one named by `path`, else the one
    built under `built`, else the shipped one. `cube_wise` (the move search's): one of cube-single or
    cube-double, run cube-wise (`CubeWorld.cube_view`)."""
    name = name or f"{world.name}-controller"
    command = command or f"cmctd-cluster train-controller --env {world.name}"
    found = find_artifact(path, built / f"{name}.pt", shipped_checkpoint(name),
                          f"no controller {name} for {world.name}: train one with `{command}`")
    return load_controller(found, (world, load_cube_world(PAIR)) if cube_wise else world)


def _move_setup(world: CubeWorld, built: Path, checkpoint: Path | None, controller: Path | None, hold: bool,
                plan_cache: bool, stack_controller: Path | str | None, place: bool) -> CubeSetup:
    model_path = find_artifact(checkpoint, built / f"{MOVES}.pt", shipped_checkpoint(MOVES),
                               f"no move planner: train one with `cmctd-cluster train --env cube-triple --moves`")
    model = load_checkpoint(model_path)
    if model.maze != MOVES or "workspace" not in model.info:
        raise UserError(f"checkpoint {model_path} is a {model.maze!r} planner, not the move planner "
                        f"({MOVES}); train one with `cmctd-cluster train --env cube-triple --moves`, or "
                        f"give --whole-plans to use a world's own planner")
    one = load_cube_world(ONE_CUBE)
    stacks = None if str(stack_controller) == "none" else _controller(
        one, None if stack_controller is None else Path(stack_controller), built, STACK_CONTROLLER,
        STACK_CONTROLLER_COMMAND, cube_wise=True)
    return CubeSetup(world, model, CubeKnowledge.from_model(world, model, hold, plan_cache, place),
                     _controller(one, controller, built, cube_wise=True), stacks)
