"""`cmctd-cluster train-controller`: train a world's low-level controller on its data and judge it in
MuJoCo on held-out episodes: a cube world's on its play data, an ant maze's on its navigate data."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cmctd.artifacts import cache_dir, val_path

from cmctd.cube import data as play_data
from cmctd.cube.files import STACK_CONTROLLER
from cmctd.cluster.commands.options import at_most
from cmctd.artifacts import output_file
from cmctd.errors import UserError
from cmctd.cube.world import CUBE_ENVS, load_cube_world
from cmctd.antmaze import data as ant_data
from cmctd.antmaze.controller import TRAINING_STEPS as ANT_STEPS, judge_controller
from cmctd.antmaze.family import split_name
from cmctd.antmaze.world import ANT_ENVS, AntWorld, load_ant_world
from cmctd.families import resolve_world
from cmctd.cube.controller import evaluate_controller
from cmctd.planning.goal_controller import (ControllerTraining, GoalController, load_controller, save_controller,
                                           train_controller)


def add_parser(sub) -> None:
    d = ControllerTraining()
    p = sub.add_parser("train-controller", help="train a cube env's or an ant maze's low-level controller",
                       description="Train the goal-conditioned controller of a cube env (on its play data) or "
                                   "an ant maze (on its navigate data) by behaviour cloning on hindsight "
                                   "subgoals up to 10 steps ahead, then judge it in MuJoCo from held-out "
                                   "validation states against the data's own actions and standing still. "
                                   "Prints JSON lines.")
    p.add_argument("--env", required=True, metavar="{" + ",".join(CUBE_ENVS + ANT_ENVS) + "}",
                   help="cube manipulation env or ant maze")
    p.add_argument("--dataset", type=Path, default=None,
                   help="training .npz (default: the cache's ENV-play-v0.npz; `cmctd-cluster dataset --env`)")
    p.add_argument("--steps", type=at_most(10_000_000, "about 150 steps/s on a CPU"), default=None,
                   help=f"gradient steps (default {d.steps}; ant mazes {ANT_STEPS})")
    p.add_argument("--batch", type=at_most(65536, "a batch must fit in memory"), default=d.batch,
                   help=f"batch size (default {d.batch})")
    p.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    p.add_argument("--threads", type=at_most(256, "more torch threads than any machine's cores"), default=d.threads,
                   help=f"torch threads (default {d.threads})")
    p.add_argument("--arm-frame", action="store_true",
                   help="observe in the arm's frame: no joint angles, cubes relative to the effector (so a "
                        "stack's heights look like the table's)")
    p.add_argument("--shares-of", default=None, metavar="CUBE_ENV",
                   help="--env cube-single: train on every cube's share of this multi-cube world's play data (the "
                        "arm and one cube at a time: stacks and unstacking included); --env cube-double: each cube "
                        "with its nearest neighbour: the move search's stack "
                        "controller (default out: CMCTD_HOME/checkpoints/cube-stack-controller.pt); judged by "
                        "benchmarks/cube_tracking.py")
    p.add_argument("--navigate-only", action="store_true",
                   help="ant mazes: train on the navigate data alone, as the paper (default: navigate and stitch; "
                        "docs/antmaze.md measures both)")
    p.add_argument("--stitch-dataset", type=Path, default=None,
                   help="ant mazes: the stitch .npz trained on beside the navigate one (default: the cache's)")
    p.add_argument("--eval-starts", type=at_most(100_000, "each start is 10 env steps"), default=200,
                   help="held-out states the controller is judged from (default 200)")
    p.add_argument("--eval-window", type=at_most(1000, "longer than a play episode"), default=None, metavar="STEPS",
                   help="judge by tracking the data's states over this many steps (default: one subgoal, "
                        "10; 200 judges what executing a plan asks of the controller)")
    p.add_argument("--eval-tolerance", type=float, default=None, metavar="M",
                   help="success radius of the judge in metres (default: cube 0.02, OGBench's task success "
                        "0.04; ant 0.5, the env's success radius)")
    p.add_argument("--evaluate", type=Path, default=None, metavar="CHECKPOINT",
                   help="only judge this controller checkpoint")
    p.add_argument("--out", type=Path, default=None,
                   help="checkpoint file (default: CMCTD_HOME/checkpoints/ENV-controller.pt)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.eval_tolerance is not None and not args.eval_tolerance > 0:
        raise UserError(f"--eval-tolerance must be a positive distance in metres, got {args.eval_tolerance}")
    family, name = resolve_world(args.env)
    if family.name == "antmaze":
        args.steps = ANT_STEPS if args.steps is None else args.steps
        return run_ant(args, load_ant_world(split_name(name)[0]))
    args.steps = ControllerTraining().steps if args.steps is None else args.steps
    if args.eval_tolerance is None:
        args.eval_tolerance = 0.02
    world = load_cube_world(args.env)
    if args.shares_of is not None:
        return run_shares(args, world, load_cube_world(args.shares_of))
    path = args.dataset or play_data.default_path(world)
    val = play_data.load_play(val_path(path), world)
    if args.evaluate is not None:
        controller = load_controller(args.evaluate, world)
    else:
        out = output_file(args.out or cache_dir() / "checkpoints" / f"{world.name}-controller.pt")
        train = play_data.load_play(path, world)
        episodes = play_data.episodes
        controller = _train(args, world, out, (episodes(train, "observations"), episodes(train, "actions"),
                                               episodes(val, "observations"), episodes(val, "actions")),
                            " --arm-frame" if args.arm_frame else "", arm_frame=args.arm_frame)
    for policy in ("learned", "replay", "still"):
        row = evaluate_controller(controller, val, starts=args.eval_starts, seed=args.seed, policy=policy,
                                  window=args.eval_window, tolerance=args.eval_tolerance)
        print(json.dumps({"env": world.name, **row}), flush=True)
    return 0


def run_shares(args: argparse.Namespace, world, source) -> int:
    """A cube-wise controller trained on every cube's share of `source`'s play data: cube-single's
    (the arm's proprioception and cube i, for each i) or cube-double's (and, at each step, the cube
    nearest cube i): `CubeWorld.cube_view`, as execution shows them; by default written where the
    move search looks for its stack controller (`cube-stack-controller.pt`). Its judge is the oracle's
    moves tracked cube-wise (`benchmarks/cube_tracking.py`): the source world's states cannot be
    restored in the smaller env that `evaluate_controller` runs."""
    if world.cubes not in (1, 2) or source.cubes <= world.cubes:
        raise UserError(f"--shares-of trains a cube-wise controller on a world with more cubes: use --env "
                        f"cube-single --shares-of cube-double|cube-triple|cube-quadruple, or --env cube-double "
                        f"--shares-of cube-triple|cube-quadruple")
    if args.evaluate is not None:
        raise UserError("--shares-of trains a controller; judge one with benchmarks/cube_tracking.py --controller")
    out = output_file(args.out or cache_dir() / "checkpoints" / f"{STACK_CONTROLLER}.pt")
    path = args.dataset or play_data.default_path(source)
    parts = []
    for p in (path, val_path(path)):
        d = play_data.load_play(p, source)
        obs, acts = play_data.episodes(d, "observations"), play_data.episodes(d, "actions")
        views = [source.cube_view(obs, None, i, world.cubes)[0] for i in range(source.cubes)]
        parts += [np.concatenate(views), np.concatenate([acts] * source.cubes)]
    _train(args, world, out, tuple(parts), f" --shares-of {source.name}" + (" --arm-frame" if args.arm_frame else ""),
           data=[source.name], arm_frame=args.arm_frame)
    print(f"judge it: python benchmarks/cube_tracking.py --env cube-triple,cube-quadruple --controller {out}")
    return 0


#: The ant judge's held-out starts per window (one subgoal; a 200-step path), and its windows.
ANT_WINDOWS = ((10, 1), (200, 2))


def run_ant(args: argparse.Namespace, world: AntWorld) -> int:
    """An ant maze's controller: trained on the navigate and stitch data (OGBench's `ob[2:]` and the
    offset to an xy subgoal up to 10 steps ahead; `--navigate-only`: the paper's navigate data alone),
    judged on one-subgoal windows and 200-step held-out navigate paths."""
    if args.arm_frame:
        raise UserError("--arm-frame is for cube worlds")
    steps = ant_data.sizes(world, "navigate")[1]
    path = args.dataset or ant_data.default_path(world, "navigate")
    val = ant_data.load_ant(val_path(path), world, "navigate")
    if args.evaluate is not None:
        controller = load_controller(args.evaluate, world)
    else:
        out = output_file(args.out or cache_dir() / "checkpoints" / f"{world.name}-controller.pt")
        kinds = ["navigate"] if args.navigate_only else ["navigate", "stitch"]
        stitch = args.stitch_dataset or ant_data.default_path(world, "stitch")
        files = {"navigate": path, "stitch": stitch}
        train_parts = [ant_data.load_ant(files[k], world, k) for k in kinds]
        val_parts = [val] + [ant_data.load_ant(val_path(files[k]), world, k) for k in kinds[1:]]
        obs, acts = ant_data.controller_episodes(world, train_parts, kinds)
        v_obs, v_acts = ant_data.controller_episodes(world, val_parts, kinds)
        controller = _train(args, world, out, (obs, acts, v_obs, v_acts),
                            " --navigate-only" if args.navigate_only else "", data=kinds)
    windows = ((args.eval_window, 1),) if args.eval_window else ANT_WINDOWS
    for window, share in windows:
        for policy in ("learned", "replay", "still"):
            row = judge_controller(world, controller, val, steps, starts=max(1, args.eval_starts // share),
                                   window=window, seed=args.seed, tolerance=args.eval_tolerance, policy=policy)
            print(json.dumps({"env": world.name, **row}), flush=True)
    return 0


def _train(args: argparse.Namespace, world, out: Path, episodes: tuple, flags: str, data: list | None = None,
           **options) -> GoalController:
    """`train_controller` on (train obs, train actions, val obs, val actions) with a progress bar; the
    command (with the world's `flags`) recorded, the checkpoint written to `out` and reported."""
    training = ControllerTraining(steps=args.steps, batch=args.batch, seed=args.seed, threads=args.threads)
    t0 = time.perf_counter()
    with tqdm(total=args.steps, desc=f"controller {world.name}", unit="step") as bar:
        def on_step(step: int, loss: float, v: float | None) -> None:
            if v is not None:
                bar.set_postfix(loss=f"{loss:.4f}", val=f"{v:.4f}")
            bar.update(1)

        controller = train_controller(world, *episodes, training=training, on_step=on_step, **options)
    controller.info["command"] = (f"cmctd-cluster train-controller --env {world.name} --steps {args.steps} "
                                  f"--batch {args.batch} --seed {args.seed}" + flags)
    if data is not None:
        controller.info["data"] = data
    digest = save_controller(controller, out)
    print(f"wrote {out} (hash {digest[:12]}) after {time.perf_counter() - t0:.0f} s; final validation "
          f"loss {controller.info['final_val_loss']:.4f}")
    return controller
