"""The two back ends side by side: the same queries in this process and on the embedded Ray.

    python benchmarks/backends.py [--maze giant] [--planners distributed,preplan] [--tasks 1-5] [--seed 0]
                                  [--lookahead 1] [--out runs/bench/backends.json]

For each planner, back end and OGBench task (seed `--seed`, default settings, data knowledge), in one
run on this machine: planning time (start-up excluded: `prepare` runs first), whether both back ends
gave the same executed plan (they must, up to float32 rounding of differently composed forward passes:
the search reads reports in canonical order; the largest difference is printed), and the model
servers' work per query: forward passes, rows (samples) computed, rows the search read (its own
`samples`), wasted rows (computed, never read: rounds started ahead of the search, calls in flight
at the stop), and the share of planning time the model server spent in forward passes. Prints a table of medians and the Ray / in-process ratio; JSON to --out.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

import numpy as np

from cmctd.cluster.commands.options import int_list
from cmctd.cluster.composers import RuntimeOptions, make_composer
from cmctd.families import resolve_world
from cmctd.planning.evaluation import run_item
from cmctd.planning.settings import PlannerSettings
from cmctd.runtime.trees import LOOKAHEAD
from cmctd.pointmaze.world import task_query


def server_totals(planner) -> tuple[int, int, float]:
    """(forward passes, rows, busy seconds) the planner's model servers have run so far."""
    stats = planner.runtime_summary().get("model_servers", [])
    return (sum(s["forward_passes"] for s in stats), sum(s["samples"] for s in stats),
            sum(s["busy_s"] for s in stats))


def run_backend(maze: str, name: str, backend: str, tasks: list[int], seed: int, lookahead: int) -> list[dict]:
    family, name_ = resolve_world(f"pointmaze-{maze}")
    setup = family.load(name_, PlannerSettings(), {})
    options = RuntimeOptions(backend=backend, lookahead=lookahead)
    planner = make_composer(name, setup, PlannerSettings(), options)
    rows = []
    try:
        planner.prepare()
        for task in tasks:
            passes0, samples0, busy0 = server_totals(planner)
            run = run_item(setup, task_query(setup.world, task), planner, seed)
            passes1, samples1, busy1 = server_totals(planner)
            read = int(run.result.stats.get("samples", 0))
            rows.append({"planner": name, "backend": backend, "task": task, "success": run.result.success,
                         "planning_s": run.result.planning_time, "plan": run.episode.plans[0],
                         "forward_passes": passes1 - passes0, "rows": samples1 - samples0, "rows_read": read,
                         "wasted_rows": max(0, samples1 - samples0 - read),
                         "server_busy_s": round(busy1 - busy0, 3)})
            print(json.dumps({k: v for k, v in rows[-1].items() if k != "plan"}), flush=True)
    finally:
        planner.close()
    return rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--maze", default="giant")
    p.add_argument("--planners", default="distributed,preplan")
    p.add_argument("--tasks", type=int_list, default=[1, 2, 3, 4, 5])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--lookahead", type=int, default=LOOKAHEAD,
                   help=f"tree rounds the Ray back end starts ahead of the one the search reads (default {LOOKAHEAD})")
    p.add_argument("--out", type=Path, default=Path("runs/bench/backends.json"))
    args = p.parse_args()
    import torch

    torch.set_num_threads(1)
    table, record = [], []
    for name in args.planners.split(","):
        local = run_backend(args.maze, name, "inprocess", args.tasks, args.seed, args.lookahead)
        remote = run_backend(args.maze, name, "ray", args.tasks, args.seed, args.lookahead)
        # the same graph path and plan, up to float32 rounding: forward passes of other batch compositions
        # (Ray merges several trees' calls) round the last bit differently
        same = all(a["plan"].shape == b["plan"].shape and np.allclose(a["plan"], b["plan"], atol=1e-4)
                   for a, b in zip(local, remote))
        diff = max((float(np.abs(a["plan"] - b["plan"]).max()) for a, b in zip(local, remote)
                    if a["plan"].shape == b["plan"].shape), default=0.0)
        med = {b: statistics.median(r["planning_s"] for r in rs) for b, rs in (("inprocess", local), ("ray", remote))}
        rows, wasted = sum(r["rows"] for r in remote), sum(r["wasted_rows"] for r in remote)
        table.append({"planner": name, "maze": args.maze, "queries": len(args.tasks), "lookahead": args.lookahead,
                      "inprocess_median_s": round(med["inprocess"], 3), "ray_median_s": round(med["ray"], 3),
                      "ratio": round(med["ray"] / med["inprocess"], 3), "same_plans": same, "max_plan_diff": diff,
                      "success": [sum(r["success"] for r in local), sum(r["success"] for r in remote)],
                      "ray_forward_passes": sum(r["forward_passes"] for r in remote), "ray_rows": rows,
                      "ray_rows_read": sum(r["rows_read"] for r in remote), "ray_wasted_rows": wasted,
                      "ray_wasted_pct": round(100 * wasted / rows, 1) if rows else 0.0,
                      **{f"{b}_server_busy_pct": round(100 * sum(r["server_busy_s"] for r in rs)
                                                       / max(1e-9, sum(r["planning_s"] for r in rs)), 1)
                         for b, rs in (("inprocess", local), ("ray", remote))}})
        record += [{k: v for k, v in r.items() if k != "plan"} for r in local + remote]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"summary": table, "queries": record}, indent=1))
    print(f"\n{'planner':<12} {'in-process s':>12} {'Ray s':>8} {'ratio':>6} {'same plans':>10} "
          f"{'passes':>7} {'rows':>8} {'read':>8} {'wasted':>7} {'server busy (in-process / Ray)':>31}")
    for t in table:
        print(f"{t['planner']:<12} {t['inprocess_median_s']:>12.2f} {t['ray_median_s']:>8.2f} {t['ratio']:>6.2f} "
              f"{str(t['same_plans']):>10} {t['ray_forward_passes']:>7} {t['ray_rows']:>8} {t['ray_rows_read']:>8} "
              f"{t['ray_wasted_pct']:>6.1f}% {t['inprocess_server_busy_pct']:>14.1f}% / {t['ray_server_busy_pct']:.1f}%")
    print(f"(medians over {len(args.tasks)} tasks of {args.maze}, seed {args.seed}; JSON in {args.out})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
