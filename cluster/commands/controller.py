"""`cmctd-cluster train-controller`: train a cube world's low-level controller on its play data and judge
it in MuJoCo on held-out episodes."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from tqdm import tqdm

from cmctd.artifacts import cache_dir, val_path

from cmctd.cube import data as play_data
from cmctd.cluster.commands.options import at_most
from cmctd.artifacts import output_file
from cmctd.errors import UserError
from cmctd.cube.world import CUBE_ENVS, load_cube_world
from cmctd.cube.controller import (ControllerTraining, evaluate_controller, load_controller, save_controller,
                                   train_controller)


def add_parser(sub) -> None:
    d = ControllerTraining()
    p = sub.add_parser("train-controller", help="train a cube env's low-level controller on its play data",
                       description="Train the goal-conditioned controller of a cube env (behaviour cloning "
                                   "on hindsight subgoals 10 steps ahead) on its play dataset, then judge "
                                   "it in MuJoCo from held-out validation states against the data's own "
                                   "actions and standing still. Prints JSON lines.")
    p.add_argument("--env", required=True, metavar="{" + ",".join(CUBE_ENVS) + "}", help="cube manipulation env")
    p.add_argument("--dataset", type=Path, default=None,
                   help="training .npz (default: the cache's ENV-play-v0.npz; `cmctd-cluster dataset --env`)")
    p.add_argument("--steps", type=at_most(10_000_000, "about 150 steps/s on a CPU"), default=d.steps,
                   help=f"gradient steps (default {d.steps})")
    p.add_argument("--batch", type=at_most(65536, "a batch must fit in memory"), default=d.batch,
                   help=f"batch size (default {d.batch})")
    p.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    p.add_argument("--threads", type=at_most(256, "more torch threads than any machine's cores"), default=d.threads,
                   help=f"torch threads (default {d.threads})")
    p.add_argument("--arm-frame", action="store_true",
                   help="observe in the arm's frame: no joint angles, cubes relative to the effector (so a "
                        "stack's heights look like the table's)")
    p.add_argument("--eval-starts", type=at_most(100_000, "each start is 10 env steps"), default=200,
                   help="held-out states the controller is judged from (default 200)")
    p.add_argument("--eval-window", type=at_most(1000, "longer than a play episode"), default=None, metavar="STEPS",
                   help="judge by tracking the data's states over this many steps (default: one subgoal, "
                        "10; 200 judges what executing a plan asks of the controller)")
    p.add_argument("--eval-tolerance", type=float, default=0.02, metavar="M",
                   help="success radius of the judge in metres (default 0.02; OGBench's task success: 0.04)")
    p.add_argument("--evaluate", type=Path, default=None, metavar="CHECKPOINT",
                   help="only judge this controller checkpoint")
    p.add_argument("--out", type=Path, default=None,
                   help="checkpoint file (default: CMCTD_HOME/checkpoints/ENV-controller.pt)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if not args.eval_tolerance > 0:
        raise UserError(f"--eval-tolerance must be a positive distance in metres, got {args.eval_tolerance}")
    world = load_cube_world(args.env)
    path = args.dataset or play_data.default_path(world)
    val = play_data.load_play(val_path(path), world)
    if args.evaluate is not None:
        controller = load_controller(args.evaluate, world)
    else:
        out = output_file(args.out or cache_dir() / "checkpoints" / f"{world.name}-controller.pt")
        train = play_data.load_play(path, world)
        episodes = lambda d, k: d[k].reshape(-1, play_data.EPISODE_STEPS, d[k].shape[-1])  # noqa: E731
        training = ControllerTraining(steps=args.steps, batch=args.batch, seed=args.seed, threads=args.threads)
        t0 = time.perf_counter()
        with tqdm(total=args.steps, desc=f"controller {world.name}", unit="step") as bar:
            def on_step(step: int, loss: float, v: float | None) -> None:
                if v is not None:
                    bar.set_postfix(loss=f"{loss:.4f}", val=f"{v:.4f}")
                bar.update(1)

            controller = train_controller(world, episodes(train, "observations"), episodes(train, "actions"),
                                          episodes(val, "observations"), episodes(val, "actions"),
                                          training=training, arm_frame=args.arm_frame, on_step=on_step)
        controller.info["command"] = (f"cmctd-cluster train-controller --env {world.name} --steps {args.steps} "
                                      f"--batch {args.batch} --seed {args.seed}" + (" --arm-frame" if args.arm_frame else ""))
        digest = save_controller(controller, out)
        print(f"wrote {out} (hash {digest[:12]}) after {time.perf_counter() - t0:.0f} s; final validation "
              f"loss {controller.info['final_val_loss']:.4f}")
    for policy in ("learned", "replay", "still"):
        row = evaluate_controller(controller, val, starts=args.eval_starts, seed=args.seed, policy=policy,
                                  window=args.eval_window, tolerance=args.eval_tolerance)
        print(json.dumps({"env": world.name, **row}), flush=True)
    return 0
