"""How often a PointMaze planner's samples cross a wall, per checkpoint: the training-length curve.

    python benchmarks/training_curve.py --maze medium \
        --checkpoints 1x=medium-10k.pt,4x=medium-40k.pt,10x=shipped [--ddim-steps 10,50] [--plans 500] [--out DIR]

For each checkpoint (LABEL=PATH; `shipped` is the maze's shipped model) the same `--plans` queries as
`benchmarks/planner.py` draws (seed 1: a free start toward a free cell 1-4 BFS cells away), one sample each,
at each of `--ddim-steps` (the planners' default 10; MCTD's reference samples with 50): plain (guidance
1.0) with and without the push on the last level (`--no-final-push`), and unguided (0.0). Judged by the
evaluator with the real map (% of plans with a step through a wall block). Writes `training-curve.json`
and `training-curve.png` (the three rates at each step count, over the labels) to `--out`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from cmctd.diffusion.model import load_checkpoint, shipped_checkpoint  # noqa: E402
from cmctd.diffusion.sampling import sample  # noqa: E402
from cmctd.pointmaze.knowledge_file import load_knowledge  # noqa: E402
from cmctd.pointmaze.world import load_world  # noqa: E402
from cmctd.cluster.commands.options import int_list  # noqa: E402
from planner import judged, queries  # noqa: E402

#: The curve's series: (label, guidance scale, final push).
SERIES = (("plain (guidance 1.0)", 1.0, True), ("plain, --no-final-push", 1.0, False), ("unguided (0.0)", 0.0, True))


def series_name(name: str, steps: int) -> str:
    return f"{name}, {steps} DDIM steps"


def window_axis(labels: list[str]) -> np.ndarray | None:
    """Labels such as "6.8x" as their multiples, so the points sit at their training length; None otherwise."""
    try:
        return np.array([float(label.rstrip("x×")) for label in labels])
    except ValueError:
        return None


def wall_rates(world, model, knowledge, n: int, ddim_steps: list[int]) -> dict:
    """% of `n` samples through a wall for each of `SERIES` at each step count (the same queries and noise
    for each)."""
    out = {}
    for steps in ddim_steps:
        for name, scale, final_push in SERIES:
            rng = np.random.default_rng(1)
            starts, goals = queries(world, n, rng)
            plans = sample(model, starts, goals, scale, "goal", steps=steps, rng=rng, limit=knowledge.step_limit,
                           final_push=final_push)
            out[series_name(name, steps)] = float(judged(world, plans, goals)["wall_pct"])
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--maze", default="medium")
    p.add_argument("--checkpoints", required=True, help="LABEL=PATH,... (PATH 'shipped': the shipped model)")
    p.add_argument("--plans", type=int, default=500)
    p.add_argument("--ddim-steps", type=int_list, default="10,50", help="DDIM step counts, comma list (default 10,50)")
    p.add_argument("--out", type=Path, default=Path("runs/training-curve"))
    args = p.parse_args()
    torch.set_num_threads(2)
    world = load_world(args.maze)
    knowledge = load_knowledge(world, "data")
    rows = []
    for item in args.checkpoints.split(","):
        label, _, path = item.partition("=")
        ck = shipped_checkpoint(args.maze) if path in ("", "shipped") else Path(path)
        rates = wall_rates(world, load_checkpoint(ck, args.maze), knowledge, args.plans, args.ddim_steps)
        rows.append({"label": label, "checkpoint": str(ck), **rates})
        print(json.dumps(rows[-1]), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "training-curve.json").write_text(json.dumps({"maze": args.maze, "plans": args.plans, "ddim_steps": args.ddim_steps, "rows": rows}, indent=1))
    fig, ax = plt.subplots(figsize=(8.4, 4.0))
    x = window_axis([r["label"] for r in rows])
    if x is None:                                       # labels that are not "N x": evenly spaced
        x = np.arange(len(rows))
    else:
        ax.set_xscale("log", base=2)
    names = [k for k in rows[0] if k not in ("label", "checkpoint")]   # every series, step count by step count
    for k, name in enumerate(names):
        i, j = divmod(k, len(SERIES))                   # colour per series, line style per step count
        ax.plot(x, [r[name] for r in rows], marker="o", color=f"C{j}", ls=("-", "--", ":", "-.")[i % 4], label=name)
    ax.axhline(10.0, color="grey", lw=0.8, ls="--", label="issue 29's goal (10 %)")
    ax.set_xticks(x, [r["label"] for r in rows])
    ax.minorticks_off()
    ax.set_xlabel("training windows (× 2.56 M: 10 000 steps of 256)")
    ax.set_ylabel("% of samples through a wall")
    ax.set_ylim(0, max(35.0, max(r[n] for r in rows for n in names) + 3))
    ax.set_title(f"pointmaze-{args.maze}: {args.plans} samples per point, judged with the map", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(args.out / "training-curve.png", dpi=110)
    print(f"wrote {args.out / 'training-curve.png'}")


if __name__ == "__main__":
    main()
