"""The most a plan cache could save the cube move search (issue 26's "≥ 5× faster"): cube
evals run with the cache off, every sampling call timed, and a call counted as a repeat when an earlier
search of the same episode already found a valid move of one of its cubes from within the cache's ε of
that cube's start toward a target within ε (what an ideal cache would answer without denoising).

    python benchmarks/cube_cache_bound.py [--env cube-quadruple] [--tasks 1-5] [--seeds 0-1]
                                          [--out runs/bench/cube_cache_bound.json]

Prints, per world, the planning time of all runs, the sampling calls and their seconds, the repeats and
theirs, and the bound: planning / (planning − the repeats' seconds). Calls sent together share their
batch's time equally.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from cmctd.cluster.cli import main as cli
from cmctd.cube import episode
from cmctd.cube import moves
from cmctd.cube.plan_cache import PLAN_CACHE_EPSILON
from cmctd.search import tree


class RepeatLog:
    """Wraps the tree's sampling, the move score and the episode's memory (module docstring)."""

    def __init__(self):
        self.found: list[tuple[int, np.ndarray, np.ndarray]] = []      # this episode's valid moves
        self.calls: list[tuple[float, bool]] = []                      # (seconds, a repeat)

    def repeat(self, objective, request) -> bool:
        cubes = objective.world.state_cubes(request.state)
        return any(i == int(c) and np.linalg.norm(key - cubes[c]) <= PLAN_CACHE_EPSILON
                   and np.linalg.norm(goal - g) <= PLAN_CACHE_EPSILON
                   for c, g in zip(request.cube, request.goal) for i, key, goal in self.found)

    def install(self) -> None:
        sample, score, begin = tree.SearchTree._sample, moves.MoveObjective.score, episode.CubeEpisode.__init__
        log = self

        def timed(self, sampler, requests, rng, steps, jump, recalled=None):
            start = time.perf_counter()
            out = sample(self, sampler, requests, rng, steps, jump, recalled)
            share = (time.perf_counter() - start) / max(1, len(requests))
            log.calls += [(share, log.repeat(self.objective, r)) for r in requests if isinstance(r, moves.MoveRequest)]
            return out

        def scored(self, plans, request):
            scores = score(self, plans, request)
            if isinstance(request, moves.MoveRequest) and len(plans) == len(request):
                for row in np.flatnonzero(scores.valid):
                    i, kept = int(request.cube[row]), scores.kept(plans, row)
                    dims = self.world.cube_dims(i)
                    if np.linalg.norm(kept[-1, dims] - request.goal[row]) <= moves.MOVE_TOLERANCE:
                        log.found.append((i, kept[0, dims].copy(), np.asarray(request.goal[row]).copy()))
            return scores

        def fresh(self, *args, **kwargs):               # a new episode: nothing found yet
            log.found.clear()
            begin(self, *args, **kwargs)

        tree.SearchTree._sample, moves.MoveObjective.score = timed, scored
        episode.CubeEpisode.__init__ = fresh


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="cube-quadruple")
    ap.add_argument("--tasks", default="1-5")
    ap.add_argument("--seeds", default="0-1")
    ap.add_argument("--out", type=Path, default=Path("runs/bench/cube_cache_bound.json"))
    args = ap.parse_args()
    rows, log = [], RepeatLog()
    log.install()
    for world in args.env.split(","):
        log.calls = []
        with tempfile.TemporaryDirectory() as folder:
            if cli(["eval", "--env", world, "--planner", "online", "--tasks", args.tasks, "--seeds", args.seeds,
                    "--no-png", "--threads", "1", "--out", folder]) != 0:
                raise SystemExit(2)
            runs = json.loads((Path(folder) / "results.json").read_text())["runs"]
        planning = sum(r["planning_time"] for r in runs)
        repeats = sum(s for s, again in log.calls if again)
        row = {"world": world, "runs": len(runs), "solved": sum(r["success"] for r in runs),
               "planning_s": round(planning, 2), "sampling_calls": len(log.calls),
               "sampling_s": round(sum(s for s, _ in log.calls), 2),
               "repeat_calls": sum(again for _, again in log.calls), "repeat_s": round(repeats, 2),
               "bound": round(planning / max(planning - repeats, 1e-9), 3)}
        rows.append(row)
        print(json.dumps(row))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
