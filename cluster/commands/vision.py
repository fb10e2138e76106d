"""`cmctd-cluster train-vision`: train a visual world's VAE, position estimator and inverse dynamics on
its frames (`cmctd.visual.vision`) and report their validation errors."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from tqdm import tqdm

from cmctd.artifacts import cache_dir, val_path

from cmctd.visual import data as visual_data
from cmctd.cluster.commands.options import at_most
from cmctd.artifacts import output_file
from cmctd.errors import UserError
from cmctd.diffusion.model import shipped_checkpoint
from cmctd.visual.vae import ENCODERS, VAEConfig
from cmctd.visual.world import VISUAL_ENVS, load_visual_world
from cmctd.visual.vision import VisionTraining, load_vision, save_vision, train_vision, validation_errors

#: Default reach of the inverse dynamics and weight of the VAE's auxiliary position loss (docs/visual.md: chosen
#: on the validation frames).
DEFAULT_REACH = 8
DEFAULT_POSITION_WEIGHT = 1000.0
DEFAULT_ENCODER = "difference"


def add_parser(sub) -> None:
    d = VisionTraining()
    p = sub.add_parser("train-vision", help="train a visual env's VAE, position estimator and inverse dynamics",
                       description="Train what a visual env's planner perceives with, on its frames: the VAE "
                                   "(8 latent numbers per 64×64 frame), then on the latents the position "
                                   "estimator (trained on the dataset's recorded positions) and the inverse "
                                   "dynamics controller. Writes one checkpoint; prints the validation errors "
                                   "(JSON).")
    p.add_argument("--env", required=True, metavar="{" + ",".join(VISUAL_ENVS) + "}", help="visual maze env")
    p.add_argument("--dataset", type=Path, default=None,
                   help="training .npz (default: the cache's ENV-navigate-v0.npz; `cmctd-cluster dataset --env`)")
    p.add_argument("--vae-steps", type=at_most(10_000_000, "about 4 steps/s on a CPU"), default=d.vae_steps,
                   help=f"VAE gradient steps (default {d.vae_steps})")
    p.add_argument("--head-steps", type=at_most(10_000_000, "about 200 steps/s on a CPU"), default=d.head_steps,
                   help=f"gradient steps of each head (default {d.head_steps})")
    p.add_argument("--reach", type=at_most(100, "the latent that far ahead is a plan's"), default=DEFAULT_REACH,
                   help=f"the inverse dynamics is trained for targets 1..REACH steps ahead (default {DEFAULT_REACH}; "
                        "1 is the paper's one-step model)")
    p.add_argument("--position-weight", type=float, default=DEFAULT_POSITION_WEIGHT, metavar="W",
                   help="weight of the auxiliary position loss on the VAE's latents while it trains (default "
                        f"{DEFAULT_POSITION_WEIGHT}; 0: the paper's plain VAE)")
    p.add_argument("--encoder", choices=ENCODERS, default=DEFAULT_ENCODER,
                   help=f"the VAE's encoder (default {DEFAULT_ENCODER}: keypoints over the frame and its difference "
                        "from the dataset's median frame; keypoints: over the frame; conv: strided convolutions)")
    p.add_argument("--init", type=Path, default=None, metavar="CHECKPOINT",
                   help="keep this vision checkpoint's VAE and train only the estimator and inverse dynamics")
    p.add_argument("--inverse-only", action="store_true",
                   help="with --init: keep its position estimator too and retrain only the inverse dynamics (the "
                        "planned states stay the same, so its planner, knowledge and waypoints serve the new one: "
                        "e.g. --reach 1, the paper's one-step controller)")
    p.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    p.add_argument("--threads", type=at_most(256, "more torch threads than any machine's cores"), default=d.threads,
                   help=f"torch threads (default {d.threads})")
    p.add_argument("--evaluate", type=Path, default=None, metavar="CHECKPOINT",
                   help="only report this vision checkpoint's validation errors")
    p.add_argument("--out", type=Path, default=None,
                   help="checkpoint file (default: CMCTD_HOME/checkpoints/ENV-vision.pt)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    world = load_visual_world(args.env)
    if args.inverse_only and args.init is None:
        raise UserError("--inverse-only retrains the controller of the vision checkpoint --init names")
    path = args.dataset or visual_data.default_path(world)
    val = visual_data.load_visual(val_path(path), world)
    if args.evaluate is not None:
        model = load_vision(args.evaluate, world.name)
        print(json.dumps({"env": world.name, "checkpoint": str(args.evaluate),
                          **validation_errors(model, val, visual_data.EPISODE_STEPS)}))
        return 0
    out = output_file(args.out or cache_dir() / "checkpoints" / f"{world.name}-vision.pt")
    train = visual_data.load_visual(path, world)
    cfg = VisionTraining(vae_steps=args.vae_steps, head_steps=args.head_steps, seed=args.seed, threads=args.threads,
                         reach=args.reach, position_weight=args.position_weight)
    if not args.position_weight >= 0:
        raise UserError(f"--position-weight must be >= 0, got {args.position_weight}")
    init = load_vision(args.init, world.name) if args.init is not None else None
    t0 = time.perf_counter()
    bars: dict[str, tqdm] = {}
    totals = {"vae": 0 if init else cfg.vae_steps, "estimator": 0 if args.inverse_only else cfg.head_steps,
              "inverse": cfg.head_steps}

    def on_step(name: str, step: int, loss: float) -> None:
        if name not in bars:
            bars[name] = tqdm(total=totals[name], desc=f"{world.name} {name}", unit="step")
        bars[name].update(1)
        if step % 20 == 0 or step == totals[name]:
            bars[name].set_postfix(loss=f"{loss:.5f}")
        if step == totals[name]:
            bars[name].close()

    model = train_vision(world.name, train, val, visual_data.EPISODE_STEPS, cfg, VAEConfig(encoder=args.encoder),
                         on_step=on_step, init=init, inverse_only=args.inverse_only)
    model.info["command"] = (f"cmctd-cluster train-vision --env {world.name} --vae-steps {args.vae_steps} "
                             f"--head-steps {args.head_steps} --reach {args.reach} --position-weight {args.position_weight} "
                             f"--encoder {model.vae.config.encoder} --seed {args.seed}"
                             + (f" --init {args.init}" if init else "") + (" --inverse-only" if args.inverse_only else ""))
    digest = save_vision(model, out)
    print(f"wrote {out} (hash {digest[:12]}) after {time.perf_counter() - t0:.0f} s")
    print(json.dumps({"env": world.name, **{k: v for k, v in model.info.items() if k.startswith("val_")}}))
    shipped = shipped_checkpoint(f"{world.name}-vision")
    if out.resolve() != shipped:
        print(f"to ship it with the package: cp {out} {shipped}")
    return 0
