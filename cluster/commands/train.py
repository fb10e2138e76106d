"""`cmctd-cluster train`: train the diffusion planner of one world (`--env`): a maze on its stitch dataset,
a cube env on its play dataset (plans of `CubeWorld.plan_states`), a visual maze on its frames' states."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from tqdm import tqdm

from cmctd.cluster.commands.options import at_most, output_file, positive_int
from cmctd.cluster.commands.worlds import add_world, dispatch
from cmctd.cluster.commands.train_visual import run_visual
from cmctd.pointmaze.family import maze_of
from cmctd.artifacts import cache_dir, val_path
from cmctd.pointmaze import dataset as ds
from cmctd.cube import data as play_data
from cmctd.cube.world import CUBE_ENVS, load_cube_world
from cmctd.cube.knowledge import data_speed
from cmctd.errors import UserError
from cmctd.diffusion.model import save_checkpoint, shipped_checkpoint
from cmctd.diffusion.network import NetConfig
from cmctd.diffusion.training import TrainConfig, init_mismatch, train
from cmctd.pointmaze.world import load_world


def add_parser(sub) -> None:
    defaults = TrainConfig()
    net = NetConfig()
    p = sub.add_parser("train", help="train the diffusion planner on a stitch or play dataset",
                       description="Train the Diffusion Forcing planner of one maze on its stitch dataset "
                                   "(generated first if missing), or of a cube env on its play dataset "
                                   "(--env). Writes a checkpoint with EMA weights.")
    add_world(p)
    p.add_argument("--vision", type=Path, default=None, metavar="CHECKPOINT",
                   help="visual envs: the vision checkpoint whose latents the planner plans (default: the one "
                        "train-vision wrote, else the shipped one)")
    p.add_argument("--horizon", type=at_most(2000, "a plan is one transformer input"), default=None,
                   help=f"cube envs: env steps per plan, a multiple of 10 (default {CUBE_HORIZON})")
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
                        f"evaluation task starts (default {CUBE_FIRST_FRAMES} for cube envs, 0 for PointMaze)")
    p.add_argument("--no-offsets", action="store_true",
                   help="cube envs: without the effector-cube and cube-cube offset features (the ablation; "
                        "an --init checkpoint without them is extended by default)")
    p.add_argument("--out", type=Path, default=None,
                   help="checkpoint file (default: CMCTD_HOME/checkpoints/MAZE.pt)")
    p.set_defaults(run=run)


#: Env steps per cube plan (the paper: 200 single, 500 multi-cube; here 200 for all, composed by the search).
CUBE_HORIZON = 200
#: Training windows starting at an episode's reset, for cube envs (every OGBench task starts at a reset;
#: otherwise 1 window in ~800).
CUBE_FIRST_FRAMES = 0.2
#: Longest Fourier period of the cube planner's position features: the arm's workspace, in metres.
CUBE_PERIOD = 1.0


def run(args: argparse.Namespace) -> int:
    if args.lr <= 0:
        raise UserError(f"--lr must be positive, got {args.lr}")
    if args.first_frames is not None and not 0 <= args.first_frames <= 1:
        raise UserError(f"--first-frames is a fraction in [0, 1], got {args.first_frames}")
    return dispatch(args, {"pointmaze": run_maze, "cube": run_cube, "visual": lambda a, w: run_visual(a, w, _train_and_save)})


def run_maze(args: argparse.Namespace, name: str) -> int:
    if args.vision is not None:
        raise UserError("--vision is for visual envs (visual-pointmaze-medium, visual-pointmaze-large)")
    if args.horizon is not None:
        raise UserError("--horizon is for cube envs; PointMaze plans are 100 steps")
    if args.no_offsets:
        raise UserError("--no-offsets is for cube envs; PointMaze states have no objects to relate")
    world = load_world(maze_of(name))
    out = output_file(args.out or cache_dir() / "checkpoints" / f"{world.name}.pt")
    path = args.dataset or ds.default_dataset_path(world.name)
    if args.dataset is None and not (path.exists() and val_path(path).exists()):
        from cmctd.cluster.commands import dataset as dataset_cmd
        print(f"no dataset in {path.parent}; generating it first")
        dataset_cmd.run_stitch(argparse.Namespace(out=path, seed=0, episodes=ds.TRAIN_EPISODES,
                                                  val_episodes=ds.VAL_EPISODES, workers=None, force=False,
                                                  stats=False), name)
    data = {}
    for split, p in (("train", path), ("val", val_path(path))):
        d = ds.load_dataset(p, world.name)
        ds.check_positions(world, d, p)
        data[split] = ds.episodes_of(d)
    # the extent of the network's learned grid: the dataset's positions with a margin (not the env map)
    positions = data["train"].reshape(-1, 2)
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    lo, hi = lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo)
    net_config = NetConfig(d_model=args.d_model, layers=args.layers,
                           extent=(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])))
    return _train_and_save(args, world.name, data, net_config, out, f"--env {name}",
                           shipped_checkpoint(world.name))


def run_cube(args: argparse.Namespace, name: str) -> int:
    if args.vision is not None:
        raise UserError("--vision is for visual envs (visual-pointmaze-medium, visual-pointmaze-large)")
    world = load_cube_world(name)
    horizon = args.horizon or CUBE_HORIZON
    if horizon % 10:
        raise UserError(f"--horizon must be a multiple of 10 (the frames per token), got {horizon}")
    out = output_file(args.out or cache_dir() / "checkpoints" / f"{world.name}.pt")
    path = args.dataset or play_data.default_path(world)
    data = {}
    for split, p in (("train", path), ("val", val_path(path))):
        obs = play_data.load_play(p, world)["observations"].reshape(-1, play_data.EPISODE_STEPS, world.obs_dim)
        data[split] = world.plan_states(obs)
    net_config = NetConfig(d_model=args.d_model, layers=args.layers, state_dim=world.state_dim, grid_dim=0,
                           plan_tokens=horizon // 10, fourier_period=CUBE_PERIOD,
                           offsets=() if args.no_offsets else world.offset_pairs)
    return _train_and_save(args, world.name, data, net_config, out, f"--env {world.name} --horizon {horizon}" + (" --no-offsets" if args.no_offsets else ""), None,
                           {"speed": data_speed(data["train"], world)}, first_frames=CUBE_FIRST_FRAMES)


def _train_and_save(args: argparse.Namespace, name: str, data: dict, net_config: NetConfig, out: Path,
                    world_flags: str, shipped: Path | None, extra_info: dict | None = None,
                    first_frames: float = 0.0) -> int:
    """Train, record the command (and `extra_info`: what the planner learned of its world beside the
    network) in the checkpoint, save it."""
    first = args.first_frames if args.first_frames is not None else first_frames
    train_config = TrainConfig(steps=args.steps, batch=args.batch, lr=args.lr, seed=args.seed,
                               threads=args.threads, val_every=min(args.val_every, args.steps), first_frame=first)
    init = None
    if args.init is not None:
        from cmctd.diffusion.model import load_checkpoint

        init = load_checkpoint(args.init, name)
        reason = init_mismatch(init.config, net_config)
        if reason:
            raise UserError(f"checkpoint {args.init}: {reason}; give the same --layers / --d-model / --horizon")
    t0 = time.perf_counter()
    with tqdm(total=args.steps, desc=f"train {name}", unit="step") as bar:
        last_val = [float("nan")]

        def on_step(step: int, loss: float, val: float | None) -> None:
            if val is not None:
                last_val[0] = val
            if step % 10 == 0 or val is not None:
                bar.set_postfix(loss=f"{loss:.4f}", val=f"{last_val[0]:.4f}")
            bar.update(1)

        model = train(data["train"], data["val"], name, net_config=net_config,
                      train_config=train_config, init=init, on_step=on_step)
    if init is not None:
        model.info["init"] = {"checkpoint": init.content_hash, "train_steps": init.info.get("train_steps"),
                              "previous": init.info.get("init")}
    model.info.update(extra_info or {})
    model.info["command"] = (f"cmctd-cluster train {world_flags} --steps {args.steps} --batch {args.batch} "
                             f"--lr {args.lr} --seed {args.seed} --d-model {args.d_model} --layers {args.layers}"
                             + (f" --first-frames {train_config.first_frame}" if train_config.first_frame else "")
                             + (f" --init {args.init}" if args.init is not None else ""))
    digest = save_checkpoint(model, out)
    print(f"wrote {out} (hash {digest[:12]}) after {time.perf_counter() - t0:.0f} s; "
          f"final validation loss {model.info['final_val_loss']:.4f}")
    if shipped is not None and out.resolve() != shipped:
        print(f"to ship it with the package: cp {out} {shipped}")
    return 0
