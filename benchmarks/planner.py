"""Benchmark of the diffusion planner: plan quality (plain vs best-of-N) and sampling throughput.

    python benchmarks/planner.py --maze medium,large,giant [--plans 500] [--knowledge data|paper|map]

Quality: `--plans` queries per maze, each from a uniformly drawn free point (cell centre + uniform
+-1.0) toward a random free cell 1-4 BFS cells away (within one 100-step horizon). "plain" is one
sample at guidance scale 1; "best-of-N" samples N over the maze's guidance set and keeps the best by
the planner's reward under `--knowledge` (which also sets the speed limit plans are projected onto:
the dataset's in the data and map modes, none in the paper mode). Judged by the evaluator with the
real map: % of plans with a step through a wall block, % with a step faster than the agent (> 0.2
per axis), and % reaching the goal (within 1.0) with no such step before arriving. Throughput: plans/s
at batch 1, 50 and 256 for full DDIM and jumpy mode, median of repeats. `--no-final-push`: plans without
guidance on the last DDIM level. Prints JSON lines and a table.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from cmctd.pointmaze.family import guidance_set
from cmctd.search.knowledge import mode_label
from cmctd.pointmaze.knowledge_file import load_knowledge
from cmctd.pointmaze.maze import STEP
from cmctd.diffusion.model import load_checkpoint, shipped_checkpoint
from cmctd.pointmaze.reward import score_plans
from cmctd.diffusion.request import DEFAULT_JUMP, DEFAULT_STEPS, candidates_request
from cmctd.diffusion.sampling import denoise, draw_noise, sample
from cmctd.pointmaze.world import load_world


def queries(world, n: int, rng: np.random.Generator):
    g = world.geometry
    free = g.free_cells
    starts, goals = [], []
    while len(starts) < n:
        s = tuple(free[rng.integers(len(free))])
        d = g.bfs(s)
        near = np.argwhere((d >= 1) & (d <= 4))
        goal = near[rng.integers(len(near))]
        starts.append(g.ij_to_xy(s) + rng.uniform(-1, 1, 2))
        goals.append(g.ij_to_xy(goal))
    return np.array(starts), np.array(goals)


def judged(world, plans: np.ndarray, goals: np.ndarray) -> dict:
    """The evaluator's view of plans [B, T, 2] toward goals [B, 2], with the real map: wall crossings,
    steps faster than the agent, and physically feasible arrival."""
    g = world.geometry
    walls = g.segment_hits_wall(plans[:, :-1], plans[:, 1:])                          # [B, T-1]
    fast = np.abs(np.diff(plans, axis=1)).max(axis=-1) > STEP + 1e-4
    near = np.linalg.norm(plans - goals[:, None], axis=-1) <= world.goal_tolerance
    arrival = np.where(near.any(axis=1), near.argmax(axis=1), -1)
    before = np.arange(plans.shape[1] - 1)[None] < np.where(arrival >= 0, arrival, 0)[:, None]
    reach = (arrival >= 0) & ~((walls | fast) & before).any(axis=1)
    return {"wall_pct": 100 * walls.any(axis=1).mean(), "fast_pct": 100 * fast.any(axis=1).mean(),
            "reach_pct": 100 * reach.mean()}


def quality(world, model, knowledge, n: int, best_n: int, steps: int, rng: np.random.Generator,
            final_push: bool = True) -> dict:
    starts, goals = queries(world, n, rng)
    plain = sample(model, starts, goals, 1.0, "goal", steps=steps, rng=rng, limit=knowledge.step_limit,
                   final_push=final_push)
    best = []
    for s, goal in zip(starts, goals):
        request = candidates_request(s, goal, guidance_set(world.name), best_n, limit=knowledge.step_limit,
                                     final_push=final_push)
        cands = denoise(model, request, draw_noise(model, best_n, rng), steps)
        sc = score_plans(knowledge, cands, goal)
        best.append(cands[int(np.argmax(sc.ranking_key()))])
    best = np.array(best)
    return {**{f"plain_{k}": v for k, v in judged(world, plain, goals).items()},
            **{f"best_{k}": v for k, v in judged(world, best, goals).items()}}


def throughput(model, world, steps: int, jump: int, batch: int, repeats: int) -> float:
    rng = np.random.default_rng(0)
    starts, goals = queries(world, batch, rng)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        sample(model, starts, goals, 1.0, steps=steps, jump=jump, rng=rng)
        times.append(time.perf_counter() - t0)
    return batch / float(np.median(times))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--maze", default="medium,large,giant")
    p.add_argument("--plans", type=int, default=500)
    p.add_argument("--best-n", type=int, default=50)
    p.add_argument("--steps", type=int, default=DEFAULT_STEPS)
    p.add_argument("--jump", type=int, default=DEFAULT_JUMP)
    p.add_argument("--checkpoint", default=None, help="checkpoint (default: the shipped one per maze)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--knowledge", default="data", help="data (default), paper or map (privileged)")
    p.add_argument("--skip-throughput", action="store_true")
    p.add_argument("--no-final-push", action="store_true",
                   help="no guidance push on the last DDIM level (cmctd.diffusion.sampling.guidance_pushes)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    rows = []
    for maze in args.maze.split(","):
        world = load_world(maze)
        model = load_checkpoint(args.checkpoint or shipped_checkpoint(maze), maze)
        knowledge = load_knowledge(world, args.knowledge)
        row = {"maze": maze, "knowledge": knowledge.mode,
               **quality(world, model, knowledge, args.plans, args.best_n, args.steps, np.random.default_rng(1),
                         final_push=not args.no_final_push)}
        if not args.skip_throughput:
            for b in (1, 50, 256):
                reps = 20 if b == 1 else 5
                row[f"full_b{b}"] = throughput(model, world, args.steps, 1, b, reps)
                row[f"jumpy_b{b}"] = throughput(model, world, args.steps, args.jump, b, reps)
        print(json.dumps(row), flush=True)
        rows.append(row)
    keys = [k for k in rows[0] if k not in ("maze", "knowledge")]
    print(f"knowledge {mode_label(args.knowledge)}")
    print("maze    " + " ".join(f"{k:>15}" for k in keys))
    for r in rows:
        print(f"{r['maze']:<7} " + " ".join(f"{r[k]:>15.1f}" for k in keys))


if __name__ == "__main__":
    main()
