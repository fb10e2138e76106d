"""`cmctd-cluster train --env visual-pointmaze-*`: the planner over estimated positions and latents of the
vision checkpoint's encoding of the frames, and the knowledge file estimated from those positions."""

from __future__ import annotations

import argparse
from pathlib import Path

from cmctd.artifacts import cache_dir, val_path

from cmctd.pointmaze import dataset as ds
from cmctd.pointmaze import knowledge_file
from cmctd.visual import data as visual_data
from cmctd.cluster.commands.options import output_file
from cmctd.errors import UserError
from cmctd.diffusion.model import shipped_checkpoint
from cmctd.diffusion.network import NetConfig
from cmctd.visual.world import load_visual_world
from cmctd.visual.files import frames_fingerprint, load_world_vision, plan_states, write_visual_knowledge


def run_visual(args: argparse.Namespace, name: str, train_and_save) -> int:
    world = load_visual_world(name)
    if args.horizon is not None and args.horizon % 10:
        raise UserError(f"--horizon must be a multiple of 10 (the frames per token), got {args.horizon}")
    if args.no_offsets:
        raise UserError("--no-offsets is for cube envs")
    horizon = args.horizon or 100
    out = output_file(args.out or cache_dir() / "checkpoints" / f"{world.name}.pt")
    vision = load_world_vision(world, args.vision)
    path = args.dataset or visual_data.default_path(world)
    data, fingerprint = {}, ""
    for split, p in (("train", path), ("val", val_path(path))):
        print(f"encoding the {split} frames of {p.name}")
        d = visual_data.load_visual(p, world)
        if split == "train":
            fingerprint = frames_fingerprint(d["observations"])
        data[split] = plan_states(vision, d["observations"], visual_data.EPISODE_STEPS)
    kpath = knowledge_file.default_path(world.name) if args.out is None else Path(out).with_name(f"{world.name}-knowledge.npz")
    write_visual_knowledge(world, vision, data["train"], kpath, fingerprint)
    positions = data["train"][..., :2].reshape(-1, 2)
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    lo, hi = lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo)
    net_config = NetConfig(d_model=args.d_model, layers=args.layers, state_dim=vision.state_dim,
                           plan_tokens=horizon // 10, extent=(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])))
    return train_and_save(args, world.name, data, net_config, out, f"--env {world.name} --horizon {horizon}",
                          shipped_checkpoint(world.name), {"vision": vision.states_key})
