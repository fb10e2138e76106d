"""`cmctd-cluster train-controller`: train a world's low-level controller on its data and judge it in
MuJoCo on held-out episodes, as its family says (`Family.controller_task`: a cube world's on its play
data, an ant maze's on its navigate data)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from tqdm import tqdm

from cmctd.artifacts import cache_dir, output_file
from cmctd.cluster.commands.options import at_most
from cmctd.cluster.commands.worlds import add_world, add_world_options, world_options, worlds_from_args
from cmctd.errors import UserError
from cmctd.planning.family import ControllerJudging, ControllerTask
from cmctd.planning.goal_controller import (ControllerTraining, GoalController, load_controller, save_controller,
                                           train_controller)

#: The families whose worlds have a learned controller.
CONTROLLED = ("cube", "antmaze")


def add_parser(sub) -> None:
    d = ControllerTraining()
    p = sub.add_parser("train-controller", help="train a cube env's or an ant maze's low-level controller",
                       description="Train the goal-conditioned controller of a cube env (on its play data) or "
                                   "an ant maze (on its navigate data) by behaviour cloning on hindsight "
                                   "subgoals up to 10 steps ahead, then judge it in MuJoCo from held-out "
                                   "validation states against the data's own actions and standing still. "
                                   "Prints JSON lines.")
    add_world(p, families=CONTROLLED)
    add_world_options(p, "train-controller")
    p.add_argument("--dataset", type=Path, default=None,
                   help="training .npz (default: the cache's ENV-play-v0.npz; `cmctd-cluster dataset --env`)")
    p.add_argument("--steps", type=at_most(10_000_000, "about 150 steps/s on a CPU"), default=None,
                   help=f"gradient steps (default {d.steps}; ant mazes 60000)")
    p.add_argument("--batch", type=at_most(65536, "a batch must fit in memory"), default=d.batch,
                   help=f"batch size (default {d.batch})")
    p.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    p.add_argument("--threads", type=at_most(256, "more torch threads than any machine's cores"), default=d.threads,
                   help=f"torch threads (default {d.threads})")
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
    (family, world), = worlds_from_args(args)
    task = family.controller_task(world, args.dataset, world_options(args, family))
    out = None
    if args.evaluate is not None:
        if task.judge is None:
            raise UserError(f"this controller is not judged here; {task.note.format(out=args.evaluate)}")
        controller = load_controller(args.evaluate, task.world)
    else:
        out = output_file(args.out or cache_dir() / "checkpoints" / f"{task.name}.pt")
        controller = _train(args, task, out)
    if task.judge is None:
        print(task.note.format(out=out))
        return 0
    judging = ControllerJudging(seed=args.seed, starts=args.eval_starts, window=args.eval_window,
                                tolerance=args.eval_tolerance)
    for row in task.judge(controller, judging):
        print(json.dumps(row), flush=True)
    return 0


def _train(args: argparse.Namespace, task: ControllerTask, out: Path) -> GoalController:
    """`train_controller` on the task's episodes with a progress bar; the command (with the world's flags)
    and the data recorded, the checkpoint written to `out` and reported."""
    steps = task.steps if args.steps is None else args.steps
    episodes = task.episodes()
    training = ControllerTraining(steps=steps, batch=args.batch, seed=args.seed, threads=args.threads)
    t0 = time.perf_counter()
    with tqdm(total=steps, desc=f"controller {task.world.name}", unit="step") as bar:
        def on_step(step: int, loss: float, v: float | None) -> None:
            if v is not None:
                bar.set_postfix(loss=f"{loss:.4f}", val=f"{v:.4f}")
            bar.update(1)

        controller = train_controller(task.world, *episodes, training=training, on_step=on_step, **task.options)
    controller.info["command"] = (f"cmctd-cluster train-controller --env {task.world.name} --steps {steps} "
                                  f"--batch {args.batch} --seed {args.seed}" + task.flags)
    if task.data is not None:
        controller.info["data"] = list(task.data)
    digest = save_controller(controller, out)
    print(f"wrote {out} (hash {digest[:12]}) after {time.perf_counter() - t0:.0f} s; final validation "
          f"loss {controller.info['final_val_loss']:.4f}")
    return controller
