"""The cube family record: OGBench's cube manipulation worlds (play data), their planners' defaults and
the hooks shared code calls (`cmctd.planning.family.Family`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from cmctd.artifacts import val_path
from cmctd.cube import data as play_data
from cmctd.cube.controller import controller_task
from cmctd.cube.episode import STEP_LIMITS, TASKS, CubeEpisode, check_tasks
from cmctd.cube.files import MOVES, REPLAN_SAMPLES, load_cube_setup
from cmctd.cube.moves import MOVE_DIM, MOVED, move_windows, workspace_of
from cmctd.diffusion.model import shipped_checkpoint
from cmctd.cube.reward import GOAL_TOLERANCE
from cmctd.cube.knowledge import CUBE_GUIDANCE, data_speed
from cmctd.cube.plotting import save_cube_episode
from cmctd.cube.world import CUBE_ENVS, load_cube_world
from cmctd.diffusion.network import NetConfig
from cmctd.errors import UserError
from cmctd.planning.data_parts import part_sizes
from cmctd.planning.run import Run
from cmctd.planning.family import (ControllerTask, DatasetRequest, ItemSpec, PlannerDefaults, Progress, Setup,
                                   TrainingSet, WorldOption, world_named)
from cmctd.planning.planner import Planner
from cmctd.planning.settings import PlannerSettings


#: Env steps per cube plan (the paper: 200 single, 500 multi-cube; here 200 for all, composed by the search).
CUBE_HORIZON = 200
#: Training windows starting at an episode's reset (every OGBench task starts at a reset; otherwise 1 window
#: in ~800).
CUBE_FIRST_FRAMES = 0.2
#: Longest Fourier period of the cube planner's position features: the arm's workspace, in metres.
CUBE_PERIOD = 1.0


class CubeFamily:
    name = "cube"
    reference = "physical minimum"
    planners = ("online", "replan", "df")
    plan_default = "online"
    eval_default = "online"
    options = (
        WorldOption("--controller", "controller", "cube worlds: controller checkpoint (default: the one "
                    "train-controller wrote, else the shipped one)", path=True),
        WorldOption("--stack-controller", "stack_controller", "cube worlds: the move search's controller for "
                    "moves from or onto a stack (default: the one train-controller --shares-of wrote, else the "
                    "shipped one; 'none': cube-single's controller for every move, the ablation)", path=True),
        WorldOption("--plan-cache", "plan_cache", "cube worlds: a search reuses the moves it solved before "
                    "instead of sampling them again (the paper's plan cache; off by default since the move "
                    "planner is conditioned on its target: cube-quadruple 98 %% with and without it, 0.97x "
                    "the planning time, docs/results.md)"),
        WorldOption("--no-hold", "no_hold", "cube worlds, ablation: sample plans without drawing the effector "
                    "onto the cube it moves"),
        WorldOption("--no-place", "no_place", "cube worlds, ablation: sample one-cube moves without drawing "
                    "the cube's first put-down onto the move's target (the move planner before 2026-12-21)"),
        WorldOption("--no-gripper-rules", "no_gripper_rules", "cube worlds, ablation: track plans without "
                    "waiting for the effector at a grasp or release, without opening a gripper the plan has "
                    "open and without aiming the carried cube (the execution before 2026-12-21's rules)"),
        WorldOption("--whole-plans", "whole_plans", "cube worlds, ablation: search plans of the whole "
                    "configuration with the world's own planner instead of one-cube moves (the design before "
                    "the move search)"),
        WorldOption("--moves", "moves", "cube worlds: train the move planner (one cube with the arm, the "
                    "cube-single state) on every cube's share of this world's play data", commands=("train",)),
        WorldOption("--no-offsets", "no_offsets", "cube worlds: train without the effector-cube and cube-cube "
                    "offset features (the ablation; an --init checkpoint without them is extended by default)",
                    commands=("train",)),
        WorldOption("--arm-frame", "arm_frame", "cube worlds: the controller observes in the arm's frame: no joint "
                    "angles, cubes relative to the effector (so a stack's heights look like the table's)",
                    commands=("train-controller",)),
        WorldOption("--shares-of", "shares_of", "--env cube-single: train the controller on every cube's share "
                    "of this multi-cube world's play data (the arm and one cube at a time: stacks and unstacking "
                    "included); --env cube-double: each cube with its nearest neighbour: the move search's stack "
                    "controller (default out: CMCTD_HOME/checkpoints/cube-stack-controller.pt); judged by "
                    "benchmarks/cube_tracking.py", commands=("train-controller",), word="CUBE_ENV"),
    )
    dataset_on_demand = False           # a play dataset takes tens of minutes: made on request only

    def worlds(self) -> tuple[str, ...]:
        return CUBE_ENVS

    def resolve(self, name: str) -> str | None:
        return world_named(name, CUBE_ENVS, ("-play-v0", "-v0"))

    def load(self, world: str, settings: PlannerSettings, options: Mapping[str, Any]) -> Setup:
        files = load_cube_setup(world, settings.checkpoint, options.get("controller"),
                                hold=not options.get("no_hold"), plan_cache=bool(options.get("plan_cache")),
                                place=not options.get("no_place"),
                                moves=not options.get("whole_plans"), stack_controller=options.get("stack_controller"))
        defaults = PlannerDefaults(guidance=CUBE_GUIDANCE, tolerance=GOAL_TOLERANCE, shortcut=False, retry=True,
                                   replan_samples=REPLAN_SAMPLES, horizon=STEP_LIMITS[files.world.cubes],
                                   progress="straight")
        stacks = files.stack_controller
        rules = not options.get("no_gripper_rules")
        about = {"planner_checkpoint": files.model.content_hash, "knowledge_detail": files.knowledge.describe(),
                 "controller_checkpoint": files.controller.content_hash,
                 "stack_controller_checkpoint": stacks.content_hash if stacks is not None else None,
                 "gripper_rules": rules}
        return Setup(self, world, files.world, files.model, files.knowledge, defaults, about=about,
                     extras={"controller": files.controller, "stack_controller": files.stack_controller,
                             "gripper_rules": rules})

    def items(self, setup: Setup, spec: ItemSpec) -> list[int]:
        for flag, given in (("--start-cell/--goal-cell", spec.start_cell or spec.goal_cell),
                            ("--random-pairs", spec.random_pairs), ("--noisy", spec.noisy)):
            if given:
                raise UserError(f"{flag} is for PointMaze; cube envs run OGBench's tasks 1-{TASKS} (--task, --tasks)")
        return check_tasks(list(spec.tasks or range(1, TASKS + 1)))

    def label(self, item: int) -> str:
        return f"task{item}"

    def episode(self, setup: Setup, item: int, seed: int, *, max_steps: int | None, noisy: bool) -> CubeEpisode:
        return CubeEpisode(setup.world, item, setup.extras["controller"], max_steps=max_steps, seed=seed,
                           stack_controller=setup.extras.get("stack_controller"),
                           gripper_rules=setup.extras.get("gripper_rules", True))

    def physical_min(self, setup: Setup, episode: CubeEpisode) -> int:
        return 0                        # no reference: the oracle's steps are not a physical minimum

    def plan_checks(self, setup: Setup, episode: CubeEpisode) -> dict:
        return {}                       # the evaluator checks the executed plans of PointMaze only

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


    # ---- offline files --------------------------------------------------------------------------------
    def files_name(self, world: str) -> str:
        return world

    def dataset_path(self, world: str) -> Path:
        return play_data.default_path(load_cube_world(world))

    def make_dataset(self, world: str, train: Path, request: DatasetRequest, progress: Progress) -> str:
        w = load_cube_world(world)
        episodes, val_episodes, workers = part_sizes(request, play_data.PLAY_EPISODES[w.name])
        play_data.generate_play(w, train, episodes, val_episodes, request.seed, workers,
                                progress=progress(f"{w.name} play", episodes + val_episodes))
        return f"{episodes} + {val_episodes} episodes of {play_data.EPISODE_STEPS} steps, {workers} processes"

    def dataset_stats(self, world: str, path: Path) -> dict:
        w = load_cube_world(world)
        return play_data.play_stats(w, play_data.load_play(path, w))

    def training_set(self, world: str, dataset: Path | None, out: Path | None, d_model: int, layers: int,
                     options: Mapping[str, Any], note: Callable[[str], None]) -> TrainingSet:
        """Plans of `CubeWorld.plan_states` (effector, gripper opening, each cube), `--horizon` env steps
        each; the data's top speed is recorded beside the network (what `CubeKnowledge` reads)."""
        w = load_cube_world(world)
        if options.get("moves"):
            return self._moves_training_set(w, dataset, d_model, layers, options)
        horizon = _horizon(options)
        data = {split: w.plan_states(obs) for split, obs in _play_episodes(w, dataset)}
        no_offsets = bool(options.get("no_offsets"))
        net_config = NetConfig(d_model=d_model, layers=layers, state_dim=w.state_dim, grid_dim=0,
                               plan_tokens=horizon // 10, fourier_period=CUBE_PERIOD,
                               offsets=() if no_offsets else w.offset_pairs)
        return TrainingSet(w.name, data, net_config, f"--env {w.name} --horizon {horizon}"
                           + (" --no-offsets" if no_offsets else ""), None,
                           {"speed": data_speed(data["train"], w)}, first_frames=CUBE_FIRST_FRAMES)

    def _moves_training_set(self, w, dataset: Path | None, d_model: int, layers: int,
                            options: Mapping[str, Any]) -> TrainingSet:
        """The move planner's training set (`cmctd.cube.moves`): one-move windows of every cube's share of
        the play data (the effector, the gripper and that cube, `CubeWorld.one_cube_state`; each window
        holds one lift of that cube, `move_windows`: stacks and unstacking included), the data's top speed
        and its workspace beside the network. The network is conditioned on where the window's cube ends
        (`NetConfig.goal_dims`): a move's target. (Whole episodes, where the arm works on another cube two
        thirds of the time on cube-triple, made a model that put its cube down in 12 of 60 candidates.)"""
        horizon = _horizon(options)
        one = load_cube_world("cube-single")
        data, cubes = {}, None
        for split, obs in _play_episodes(w, dataset):
            states = w.plan_states(obs)
            data[split] = np.concatenate([move_windows(w.one_cube_state(states, i), horizon) for i in range(w.cubes)])
            if not len(data[split]):
                raise UserError(f"the {split} split of {dataset or play_data.default_path(w)} holds no cube lift "
                                f"to learn a move from; it is too small to train on")
            cubes = w.cube_positions(obs) if cubes is None else cubes
        net_config = NetConfig(d_model=d_model, layers=layers, state_dim=MOVE_DIM, grid_dim=0,
                               plan_tokens=horizon // 10, fourier_period=CUBE_PERIOD, offsets=one.offset_pairs,
                               goal_dims=tuple(range(MOVED.start, MOVED.stop)))
        info = {"speed": data_speed(data["train"], one), "workspace": workspace_of(cubes).to_dict(),
                "moves_from": w.name}
        return TrainingSet(MOVES, data, net_config, f"--env {w.name} --moves --horizon {horizon}",
                           shipped_checkpoint(MOVES), info, first_frames=0.0, init_from=("cube-single",))

    def make_knowledge(self, world: str, dataset: Path | None, out: Path | None, options: Mapping[str, Any]) -> dict:
        raise UserError(f"{world} has no knowledge file: what a cube planner knows (the data's top speed) is "
                        f"recorded in its checkpoint by `cmctd-cluster train --env {world}`")

    def make_waypoints(self, world: str, dataset: Path | None, out: Path | None, count: int | None, seed: int) -> str:
        raise UserError(f"{world} has no waypoints (its planners: {', '.join(self.planners)})")

    def controller_task(self, world: str, dataset: Path | None, options: Mapping[str, Any]) -> ControllerTask:
        return controller_task(load_cube_world(world), dataset, arm_frame=bool(options.get("arm_frame")),
                               shares_of=options.get("shares_of"))


def _horizon(options: Mapping[str, Any]) -> int:
    """`--horizon` (default `CUBE_HORIZON`), checked: a multiple of the 10 frames per token."""
    horizon = options.get("horizon") or CUBE_HORIZON
    if horizon % 10:
        raise UserError(f"--horizon must be a multiple of 10 (the frames per token), got {horizon}")
    return horizon


def _play_episodes(w, dataset: Path | None):
    """('train' | 'val', observations [E, 1001, obs_dim]) of `w`'s play dataset (`dataset` or the cache's)."""
    path = dataset or play_data.default_path(w)
    for split, p in (("train", path), ("val", val_path(path))):
        yield split, play_data.episodes(play_data.load_play(p, w), "observations")


FAMILY = CubeFamily()
