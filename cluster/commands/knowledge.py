"""`cmctd-cluster knowledge`: estimate what a world's planners know from its dataset alone
(`Family.make_knowledge`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cmctd.cluster.commands.worlds import add_world, add_world_options, world_options, worlds_from_args


def add_parser(sub) -> None:
    p = sub.add_parser("knowledge", help="estimate free space and speed from a world's dataset (data knowledge)",
                       description="Estimate what the planners know of a world from its offline dataset alone: "
                                   "the per-step speed limit and the free space (visited positions on a "
                                   "lattice one top-speed step apart, closed with a small radius; a visual "
                                   "world's from the positions its vision checkpoint reads off the frames, with "
                                   "the graph composers' waypoints beside it). Writes the knowledge file the "
                                   "planners read in the default `data` mode (npz, content-hashed). The env's "
                                   "map is only used, with --compare, to report how the estimate differs from it.")
    add_world(p)
    add_world_options(p, "knowledge")
    p.add_argument("--dataset", type=Path, default=None, help="training dataset (default: the generated one)")
    p.add_argument("--out", type=Path, default=None,
                   help="knowledge file (default: $CMCTD_HOME/knowledge/NAME-knowledge.npz)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    (family, world), = worlds_from_args(args)
    summary = family.make_knowledge(world, args.dataset, args.out, world_options(args, family))
    print(json.dumps(summary, indent=1))
    return 0
