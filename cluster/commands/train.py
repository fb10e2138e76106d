"""`cmctd-cluster train`: train the diffusion planner of one world (`--env`) on what its family makes of
its dataset (`Family.training_set`: a maze's stitch positions, a cube world's planned states, a visual
maze's estimated positions and latents)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from tqdm import tqdm

from cmctd.artifacts import cache_dir, output_file, val_path
from cmctd.cluster.commands.dataset import make as make_dataset
from cmctd.cluster.commands.options import at_most, positive_int
from cmctd.cluster.commands.worlds import add_world, add_world_options, world_options, worlds_from_args
from cmctd.diffusion.model import load_checkpoint, save_checkpoint
from cmctd.diffusion.network import NetConfig
from cmctd.diffusion.training import TrainConfig, init_mismatch, snapshot, train
from cmctd.diffusion.training_state import state_path
from cmctd.errors import UserError
from cmctd.planning.family import DatasetRequest, TrainingSet


def add_parser(sub) -> None:
    defaults = TrainConfig()
    net = NetConfig()
    p = sub.add_parser("train", help="train a world's diffusion planner on its dataset",
                       description="Train the Diffusion Forcing planner of one world on its offline dataset: a "
                                   "maze's stitch data (generated first if missing), a cube world's play data, "
                                   "a visual maze's frames (through its vision checkpoint; writes the knowledge "
                                   "file and waypoints too). Writes a checkpoint with EMA weights.")
    add_world(p)
    add_world_options(p, "train")
    p.add_argument("--horizon", type=at_most(2000, "a plan is one transformer input"), default=None,
                   help="env steps per plan, a multiple of 10 (default: cube 200, visual and PointMaze 100; PointMaze "
                        "keeps 10 tokens of HORIZON/10 frames: a DataStitch planner, `datastitch`, takes 500)")
    p.add_argument("--dataset", type=Path, default=None,
                   help="training .npz (default: the cache; generated if missing)")
    p.add_argument("--steps", type=at_most(10_000_000, "about 10 steps/s on a CPU"), default=defaults.steps, help=f"gradient steps (default {defaults.steps})")
    p.add_argument("--batch", type=at_most(65536, "a batch must fit in memory"), default=defaults.batch, help=f"batch size (default {defaults.batch})")
    p.add_argument("--lr", type=float, default=defaults.lr, help=f"peak learning rate (default {defaults.lr})")
    p.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    p.add_argument("--threads", type=at_most(256, "more torch threads than any machine's cores"), default=defaults.threads, help="torch threads (default 2)")
    p.add_argument("--d-model", type=at_most(4096, "a checkpoint must stay small"), default=net.d_model, help=f"width (default {net.d_model})")
    p.add_argument("--layers", type=at_most(64, "a checkpoint must stay small"), default=net.layers, help=f"transformer layers (default {net.layers})")
    p.add_argument("--val-every", type=positive_int, default=defaults.val_every, help="validate every N steps")
    p.add_argument("--init", type=Path, default=None, metavar="CHECKPOINT",
                   help="start from this checkpoint's weights (same world and network; a fresh schedule): "
                        "longer training in several runs")
    p.add_argument("--first-frames", type=float, default=None, metavar="FRAC",
                   help="fraction of training windows starting at an episode's first state, where every "
                        "evaluation task starts (default: cube worlds 0.2, others 0)")
    p.add_argument("--position-loss", type=float, default=0.0, metavar="W",
                   help="weight of a loss on the plan's positions beside its increments' (default 0: off, as "
                        "the shipped models; the increments' loss lets a small bias repeated along a plan "
                        "drift it far: docs/results.md)")
    p.add_argument("--out", type=Path, default=None,
                   help="checkpoint file (default: CMCTD_HOME/checkpoints/NAME.pt)")
    p.add_argument("--restart", action="store_true",
                   help="begin again, discarding the state an interrupted run of this training saved "
                        "(OUT.resume; by default the same command goes on from it)")
    p.add_argument("--snapshot", type=Path, default=None, metavar="FILE",
                   help="write the EMA weights of the state this training saved so far (OUT.resume, every 500 "
                        "steps) to FILE and exit, training nothing: the same command plus --snapshot judges a "
                        "long training half-way while it runs on")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.lr <= 0:
        raise UserError(f"--lr must be positive, got {args.lr}")
    if args.first_frames is not None and not 0 <= args.first_frames <= 1:
        raise UserError(f"--first-frames is a fraction in [0, 1], got {args.first_frames}")
    if not 0 <= args.position_loss <= 1000:
        raise UserError(f"--position-loss is a weight in [0, 1000], got {args.position_loss}")
    (family, world), = worlds_from_args(args)
    options = {**world_options(args, family), "horizon": args.horizon}
    out = output_file(args.out or cache_dir() / "checkpoints" / f"{family.files_name(world)}.pt")
    if args.dataset is None and family.dataset_on_demand:
        path = family.dataset_path(world)
        if not (path.exists() and val_path(path).exists()):
            print(f"no dataset in {path.parent}; generating it first")
            make_dataset(family, world, path, DatasetRequest())
    training = family.training_set(world, args.dataset, args.out and out, args.d_model, args.layers, options, print)
    file_name = training.out_name or training.name
    if args.out is None and file_name != family.files_name(world):        # e.g. the cube move planner
        out = output_file(cache_dir() / "checkpoints" / f"{file_name}.pt")
    return _train_and_save(args, training, out)


def _train_and_save(args: argparse.Namespace, training: TrainingSet, out: Path) -> int:
    """Train, record the command (and `training.info`: what the planner learned of its world beside the
    network) in the checkpoint, save it."""
    name, data, net_config, shipped = training.name, training.data, training.net_config, training.shipped
    first = args.first_frames if args.first_frames is not None else training.first_frames
    train_config = TrainConfig(steps=args.steps, batch=args.batch, lr=args.lr, seed=args.seed,
                               threads=args.threads, val_every=min(args.val_every, args.steps), first_frame=first,
                               position_weight=args.position_loss)
    init = None
    if args.init is not None:
        init = load_checkpoint(args.init)
        if init.maze not in (name,) + training.init_from:
            raise UserError(f"checkpoint {args.init} is a {init.maze!r} planner; --init takes one of "
                            f"{', '.join((name,) + training.init_from)}")
        reason = init_mismatch(init.config, net_config)
        if reason:
            raise UserError(f"checkpoint {args.init}: {reason}; give the same --layers / --d-model / --horizon")
    resume = state_path(out)
    if args.snapshot is not None:
        if args.restart:
            raise UserError("--snapshot reads the state that --restart would discard; give one of them")
        target = output_file(args.snapshot)
        model = snapshot(data["train"], data["val"], name, net_config=net_config, train_config=train_config,
                         init=init, resume=resume)
        _record(model, args, training, train_config, init)
        digest = save_checkpoint(model, target)
        print(f"wrote {target} (hash {digest[:12]}): the EMA weights at step {model.info['train_steps']} of "
              f"{args.steps}; validation loss {model.info['final_val_loss']:.4f}")
        return 0
    if args.restart:
        resume.unlink(missing_ok=True)
    elif resume.is_file():
        print(f"going on from the state an earlier run of this training saved in {resume} (--restart: begin again)")
    t0 = time.perf_counter()
    with tqdm(total=args.steps, desc=f"train {name}", unit="step") as bar:
        last_val = [float("nan")]

        def on_step(step: int, loss: float, val: float | None) -> None:
            if val is not None:
                last_val[0] = val
            if step % 10 == 0 or val is not None:
                bar.set_postfix(loss=f"{loss:.4f}", val=f"{last_val[0]:.4f}")
            bar.update(step - bar.n)

        model = train(data["train"], data["val"], name, net_config=net_config,
                      train_config=train_config, init=init, on_step=on_step, resume=resume)
    _record(model, args, training, train_config, init)
    digest = save_checkpoint(model, out)
    resume.unlink(missing_ok=True)
    print(f"wrote {out} (hash {digest[:12]}) after {time.perf_counter() - t0:.0f} s; "
          f"final validation loss {model.info['final_val_loss']:.4f}")
    if shipped is not None and out.resolve() != shipped:
        print(f"to ship it with the package: cp {out} {shipped}")
    return 0


def _record(model, args: argparse.Namespace, training: TrainingSet, train_config: TrainConfig, init) -> None:
    """Put the training's command, its initial model and what the planner learned of its world beside
    the network (`training.info`) in the checkpoint's info."""
    if init is not None:
        model.info["init"] = {"checkpoint": init.content_hash, "train_steps": init.info.get("train_steps"),
                              "previous": init.info.get("init")}
    model.info.update(training.info)
    model.info["command"] = (f"cmctd-cluster train {training.flags} --steps {args.steps} --batch {args.batch} "
                             f"--lr {args.lr} --seed {args.seed} --d-model {args.d_model} --layers {args.layers}"
                             + (f" --first-frames {train_config.first_frame}" if train_config.first_frame else "")
                             + (f" --position-loss {args.position_loss}" if args.position_loss else "")
                             + (f" --init {args.init}" if args.init is not None else ""))
