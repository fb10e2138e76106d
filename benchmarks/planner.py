"""Benchmark of the diffusion planner: plan quality (plain vs best-of-N) and sampling throughput.

    python benchmarks/planner.py --maze medium,large,giant [--plans 500] [--checkpoint FILE]

Quality: `--plans` queries per maze, each from a uniformly drawn free point (cell centre + uniform
+-1.0) toward a random free cell 1-4 BFS cells away (within one 100-step horizon). "plain" is one
sample at guidance scale 1; "best-of-N" samples N over the maze's guidance set and keeps the best by
reward. Reported: % valid (no per-axis jump > 1.0 and no wall crossing before arrival), % within the
speed limit (every step <= 0.3 per axis over the whole plan: 1.5x the agent's 0.2) and % reaching the
goal (within 1.0). Throughput: plans/s at batch 1, 50 and 256 for full DDIM and jumpy mode, median of
repeats. Prints JSON lines and a table.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from cmctd.guidance import guidance_set
from cmctd.model import load_checkpoint, shipped_checkpoint
from cmctd.reward import score_plans
from cmctd.request import DEFAULT_JUMP, DEFAULT_STEPS, candidates_request
from cmctd.sampling import denoise, draw_noise, sample
from cmctd.worlds import load_world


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


def quality(world, model, n: int, best_n: int, steps: int, rng: np.random.Generator) -> dict:
    starts, goals = queries(world, n, rng)
    g = world.geometry
    plain = sample(model, starts, goals, 1.0, "goal", steps=steps, rng=rng)
    sp = score_plans(g, plain, goals)
    best = []
    for s, goal in zip(starts, goals):
        request = candidates_request(s, goal, guidance_set(world.name), best_n)
        cands = denoise(model, request, draw_noise(model, best_n, rng), steps)
        sc = score_plans(g, cands, goal)
        best.append(cands[int(np.argmax(sc.ranking_key()))])
    best = np.array(best)
    sb = score_plans(g, best, goals)

    def speed_ok(p):
        return (np.abs(np.diff(p, axis=1)).max(axis=(1, 2)) <= 0.3)

    return {"plain_valid_pct": 100 * sp.valid.mean(), "plain_speed_pct": 100 * speed_ok(plain).mean(),
            "plain_reach_pct": 100 * (sp.valid & (sp.arrival >= 0)).mean(),
            "best_valid_pct": 100 * sb.valid.mean(), "best_speed_pct": 100 * speed_ok(best).mean(),
            "best_reach_pct": 100 * (sb.valid & (sb.arrival >= 0)).mean()}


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
    p.add_argument("--skip-throughput", action="store_true")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    rows = []
    for maze in args.maze.split(","):
        world = load_world(maze)
        model = load_checkpoint(args.checkpoint or shipped_checkpoint(maze), maze)
        row = {"maze": maze, **quality(world, model, args.plans, args.best_n, args.steps,
                                       np.random.default_rng(1))}
        if not args.skip_throughput:
            for b in (1, 50, 256):
                reps = 20 if b == 1 else 5
                row[f"full_b{b}"] = throughput(model, world, args.steps, 1, b, reps)
                row[f"jumpy_b{b}"] = throughput(model, world, args.steps, args.jump, b, reps)
        print(json.dumps(row), flush=True)
        rows.append(row)
    keys = [k for k in rows[0] if k != "maze"]
    print("maze    " + " ".join(f"{k:>15}" for k in keys))
    for r in rows:
        print(f"{r['maze']:<7} " + " ".join(f"{r[k]:>15.1f}" for k in keys))


if __name__ == "__main__":
    main()
