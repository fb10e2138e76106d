"""What a cube planner's samples are worth before any search: from OGBench's task starts, the share of
plans that pass the cube tests, arrive, both, and that move a cube without the effector (untouched),
and where a planned cube moves (faster than the untouched test's 3 mm per step), the share of those
frames with the effector within 1.5 cm of it (held; the play data's: 99 %).

    python benchmarks/cube_plans.py --env cube-single [--checkpoint A.pt B.pt ...] [--samples 40]

For each checkpoint (default: the one `eval --env` would load), sampled without and with the hold rule
(`--no-hold` and the default), each of tasks 1-5 (seed 0) and each guidance level of {0, 1, 2, 4}:
`--samples` plans of 10 DDIM steps from the task's start state with the object-wise request of the
Online Composer; prints one line per checkpoint, hold and level (means over the five tasks) and writes
JSON to --out.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from cmctd.cube.family import FAMILY as CUBE
from cmctd.cube.reward import CubeRules, fast, implausible
from cmctd.planning.registry import search_spec
from cmctd.planning.settings import PlannerSettings
from cmctd.diffusion.sampling import denoise, draw_noise

LEVELS = (0.0, 1.0, 2.0, 4.0)
#: How near the effector a moving cube counts as held (metres).
HELD = 0.015


def held_share(cubes: np.ndarray, effector: np.ndarray, rules: CubeRules = CubeRules()) -> float:
    """Of the frames at which a cube moves faster than `rules.slide` per step, the share with the
    effector within `HELD` of it (cubes [B, T, n, 3], effector [B, T, 3]); nan with no such frame."""
    carried = fast(cubes, rules)
    near = np.linalg.norm(cubes - effector[:, :, None], axis=-1) <= HELD
    return float(near[carried].mean()) if carried.any() else float("nan")


def measure(env: str, checkpoint: Path | None, samples: int, hold: bool) -> dict:
    settings = PlannerSettings(checkpoint=checkpoint)
    setup = CUBE.load(env, settings, {"no_hold": not hold})
    rows = {g: [] for g in LEVELS}
    for task in range(1, 6):
        episode = CUBE.episode(setup, task, 0, max_steps=None, noisy=False)
        for g in LEVELS:
            spec = replace(search_spec(setup, settings), target=tuple(episode.target), guidance=(g,))
            objective = setup.knowledge.objective(spec)
            request = objective.request(np.array(episode.states[-1:]), samples)
            plans = denoise(setup.model, request, draw_noise(setup.model, samples, np.random.default_rng(task)), 10)
            scores = objective.score(plans, request)
            cubes = objective.cubes_of(plans)
            verdicts = implausible(cubes, setup.knowledge.rules, effector=plans[..., :3])
            rows[g].append([scores.valid.mean(), (scores.arrival >= 0).mean(),
                            (scores.valid & (scores.arrival >= 0)).mean(), verdicts["untouched"].any(axis=1).mean(),
                            held_share(cubes, plans[..., :3], setup.knowledge.rules)])
        episode.close()
    keys = ("valid", "arrive", "valid_and_arrive", "untouched", "held")
    return {"checkpoint": setup.model.content_hash[:12], "hold": hold,
            "levels": {str(g): dict(zip(keys, np.mean(r, axis=0).round(3).tolist())) for g, r in rows.items()}}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="cube-single")
    p.add_argument("--checkpoint", type=Path, nargs="*", default=[None])
    p.add_argument("--samples", type=int, default=40)
    p.add_argument("--out", type=Path, default=Path("runs/bench/cube_plans.json"))
    args = p.parse_args()
    import torch

    torch.set_num_threads(2)
    results = []
    for ck in args.checkpoint:
        for hold in (False, True):
            r = measure(args.env, ck, args.samples, hold)
            results.append(r)
            for g, m in r["levels"].items():
                print(f"{r['checkpoint']} hold {'on ' if hold else 'off'} guidance {g}: valid {m['valid']:.3f}  "
                      f"arrive {m['arrive']:.3f}  valid & arrive {m['valid_and_arrive']:.3f}  "
                      f"untouched {m['untouched']:.3f}  held {m['held']:.3f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"env": args.env, "samples": args.samples, "results": results}, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
