"""`cmctd-cluster datastitch`: the DataStitch baseline's dataset (`cmctd.pointmaze.datastitch`): a maze's
stitch trajectories lengthened five-fold by planned bridges between its own episodes, for a planner of
a longer horizon (`train --dataset ... --horizon 500`)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from cmctd.artifacts import output_file, val_path
from cmctd.cluster.commands.options import Bars, at_most
from cmctd.cluster.commands.worlds import add_world, worlds_from_args
from cmctd.diffusion.model import load_model
from cmctd.planning import dataset_file
from cmctd.pointmaze import dataset as ds
from cmctd.pointmaze.datastitch import FACTOR, dataset_name, make_datastitch
from cmctd.pointmaze.family import guidance_set, maze_of
from cmctd.pointmaze.knowledge_file import load_knowledge
from cmctd.pointmaze.world import load_world


def add_parser(sub) -> None:
    p = sub.add_parser("datastitch", help="lengthen a maze's stitch data five-fold (the DataStitch baseline)",
                       description=f"The paper's DataStitch data: each trajectory {FACTOR} stitch episodes joined "
                                   "by bridges the maze's planner samples between an episode's end and another's "
                                   "start (plausible under the data knowledge), the bridges' actions from an "
                                   "inverse dynamics fitted on the data. Writes NAME.npz and NAME-val.npz in "
                                   "OGBench's layout (and which steps are bridges); then train a planner on it "
                                   "with `train --dataset NAME.npz --horizon 500 --out FILE`.")
    add_world(p, families=("pointmaze",))
    p.add_argument("--dataset", type=Path, default=None,
                   help="the stitch dataset to lengthen (default: the cache's; `cmctd-cluster dataset --env`)")
    p.add_argument("--checkpoint", type=Path, default=None,
                   help="the planner that samples the bridges (default: the shipped one)")
    p.add_argument("--out", type=Path, default=None,
                   help="training file (default: the cache's pointmaze-MAZE-datastitch-v0.npz)")
    p.add_argument("--trajectories", type=at_most(1_000_000, "each is five episodes"), default=None,
                   help=f"lengthened training trajectories (default: a {FACTOR}th of the episodes, the same "
                        "steps in all; the validation split gets a tenth)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws and the bridges (default 0)")
    p.add_argument("--force", action="store_true", help="make it again even if the files exist")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    (_, world), = worlds_from_args(args)
    maze = maze_of(world)
    w = load_world(maze)
    source = args.dataset or ds.default_dataset_path(maze)
    out = output_file(args.out or dataset_file.default_path(dataset_name(maze)))
    if out.exists() and val_path(out).exists() and not args.force:
        print(f"{out} exists (use --force to make it again)")
        return 0
    knowledge = load_knowledge(w, "data")
    model = load_model(maze, args.checkpoint)
    t0 = time.perf_counter()
    bars = Bars(unit="join")
    try:
        made = make_datastitch(w, model, knowledge, guidance_set(maze), source, out, args.seed, args.trajectories, bars)
    finally:
        bars.close()
    print(f"wrote {out} and {val_path(out).name} ({made}) in {time.perf_counter() - t0:.0f} s")
    return 0
