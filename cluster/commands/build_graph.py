"""`cmctd-cluster build-graph`: the Preplan Composer's offline plan graph, one tree per waypoint pair."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from tqdm import tqdm

from cmctd.cluster.commands.options import MAX_BUDGET, MAX_SAMPLES, add_knowledge, at_most
from cmctd.artifacts import output_file
from cmctd.cluster.commands.worlds import add_world, add_world_options, world_options, worlds_from_args
from cmctd.cluster.composers import RuntimeOptions, check_backend, make_backend
from cmctd.families import FAMILIES
from cmctd.planning.registry import search_spec
from cmctd.planning.settings import PlannerSettings
from cmctd.search.knowledge import check_mode
from cmctd.runtime.preplan import BuildSettings, grow_pairs, open_graph, pending_pairs
from cmctd.search import graph_file

#: Most tree actors a build starts by default: each is a Python process of about 124 MB (measured), so
#: 100 is about 12 GB; a longer pair list (`--pairs all`) is worked through by that many actors.
MAX_TREES = 100


def tree_actors(pending: int, requested: int | None) -> int:
    """Tree actors a build starts: `requested`, else one per pending pair up to MAX_TREES; never more
    actors than pairs, and none when nothing is left to build."""
    return min(pending, requested or MAX_TREES)


def add_parser(sub) -> None:
    p = sub.add_parser("build-graph", help="build the Preplan Composer's waypoint plan graph",
                       description="Grow an Online Composer tree for every waypoint pair within reach (position "
                                   "guidance toward the other waypoint), on Ray tree actors sharing the "
                                   "model server, and write the edges to a msgpack graph file pair by pair. "
                                   "Run it again to resume an interrupted build.")
    add_world(p, families=tuple(f.name for f in FAMILIES if "preplan" in f.planners))
    add_world_options(p, "build-graph")
    add_knowledge(p)
    p.add_argument("--out", type=Path, default=None,
                   help="graph file (default: $CMCTD_HOME/graphs/MAZE.msgpack; MAZE-MODE.msgpack for the "
                        "paper and map knowledge)")
    p.add_argument("--force", action="store_true", help="start over instead of resuming")
    p.add_argument("--pairs", default=None,
                   help="which waypoint pairs get a tree: 'neighbours' (default: within one edge's reach and "
                        "no other waypoint on the way, in known distances), 'reach' (within reach), 'all' (every "
                        "pair, as the paper; the default with --knowledge paper, which knows no distances)")
    p.add_argument("--edge-iterations", type=at_most(MAX_BUDGET, "each iteration is a denoising call"), default=None,
                   help="search cap per edge tree (default: the paper's 20, giant 10)")
    p.add_argument("--edge-concat", type=at_most(100, "a stitched plan of more than 100 plans outlasts any episode"), default=None,
                   help="plans per edge (default: the paper's 2, giant 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the edge trees (default 0)")
    p.add_argument("--checkpoint", type=Path, default=None, help="model checkpoint (default: the shipped one)")
    p.add_argument("--samples", type=at_most(MAX_SAMPLES, "an expansion denoises its candidates together"), default=None, help="candidates per expansion (default 50)")
    p.add_argument("--backend", default="ray", help="'ray' (tree actors, default) or 'inprocess'")
    p.add_argument("--address", default=None,
                   help="Ray cluster: 'auto' or HOST:PORT (default: $RAY_ADDRESS, else an embedded local Ray)")
    p.add_argument("--trees", type=at_most(1000, "each tree actor is a Python process of about 124 MB"), default=None,
                   help=f"tree actors (default: one per pair still to build, at most {MAX_TREES}); with fewer "
                        "actors than pairs each actor takes the next pair when it is free")
    p.add_argument("--threads", type=at_most(256, "more torch threads than any machine's cores"), default=1, help="torch threads per model server (default 1)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import torch

    check_backend(args.backend)
    (family, world), = worlds_from_args(args)
    torch.set_num_threads(args.threads)
    planner = PlannerSettings(checkpoint=args.checkpoint, samples=args.samples, knowledge=check_mode(args.knowledge),
                              knowledge_file=args.knowledge_file)
    setup = family.load(world, planner, world_options(args, family))
    knowledge, model, waypoints, spec = setup.knowledge, setup.model, family.waypoints(setup), search_spec(setup, planner)
    pairs = args.pairs or ("all" if knowledge.paper_agent else "neighbours")
    settings = BuildSettings.of(setup.defaults.edge_limits, iterations=args.edge_iterations,
                                max_concat=args.edge_concat, pairs=pairs, seed=args.seed)
    path = output_file(args.out or graph_file.default_path(knowledge.world_name, knowledge.mode))
    graph = open_graph(knowledge, waypoints, spec, model.horizon, settings, path, model.content_hash,
                       force=args.force)
    trees = tree_actors(len(pending_pairs(graph)), args.trees)
    options = RuntimeOptions(backend="inprocess" if trees == 0 else args.backend, address=args.address)
    backend = make_backend(setup.server, model, trees, options, args.threads, coordinator=False)
    try:
        backend.prepare()
    except BaseException:
        backend.close()
        raise
    where = backend.description if trees else "nothing left to build"
    t0 = time.perf_counter()
    resumed = len(graph.done)
    state = {"edges": len(graph.edges())}
    bar = tqdm(total=len(graph.pairs), initial=resumed, desc=f"{setup.name} pairs", unit="pair")
    bar.set_postfix(edges=state["edges"])

    def on_pair(graph, pair, edges) -> None:
        state["edges"] += len(edges)
        bar.set_postfix(edges=state["edges"])
        bar.update(1)

    try:
        grow_pairs(graph, knowledge, spec, model.horizon, settings, backend, path, on_pair=on_pair)
    except KeyboardInterrupt:
        bar.close()
        print(f"interrupted: the finished pairs are in {path}; run the same command to resume")
        return 130
    finally:
        backend.close()
    bar.close()
    seconds = time.perf_counter() - t0
    edges = graph.edges()
    connected = len({e.a for e in edges} | {e.b for e in edges})
    summary = {"world": setup.name, "knowledge": knowledge.describe(), "file": str(path), "bytes": path.stat().st_size, "pairs": len(graph.pairs),
               "pairs_built_now": len(graph.pairs) - resumed, "edges": len(edges),
               "waypoints_connected": connected, "waypoints": len(waypoints), "seconds": round(seconds, 1),
               "runtime": where, "settings": graph.settings}
    path.with_suffix(".json").write_text(json.dumps(summary, indent=1))
    print(f"{setup.name} [{knowledge.label}]: {len(graph.pairs)} pairs, {len(edges)} edges, {connected}/{len(waypoints)} waypoints "
          f"connected, {seconds:.1f} s ({where}); wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return 0
