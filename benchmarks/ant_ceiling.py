"""What a perfect controller would give the ant planners: each run twice from the same reset and seed, the
planner's routes walked by the learned controller (as `eval` does) and by the data generator's gait.

    python benchmarks/ant_ceiling.py --env antmaze-giant --planner distributed,preplan --tasks 1-5 --seeds 0-2

The planner and its searches are the same in both arms (same seed, same knowledge); only who walks the
route differs (`cmctd.antmaze.oracle.GaitTracking`: the expert's gait toward the same subgoal, 10 route
points ahead of progress). The gait arm is privileged (the data generator's internals): a diagnostic of
where runs fail, never a planner result. Prints a JSON line per run and a table; in process.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from cmctd.antmaze.family import FAMILY
from cmctd.antmaze.oracle import GaitTracking
from cmctd.cluster.composers import RuntimeOptions, make_composer
from cmctd.cluster.commands.options import int_list
from cmctd.planning.family import ItemSpec
from cmctd.planning.settings import PlannerSettings


def run(setup, planner, item, seed: int, gait: bool) -> dict:
    """One run of `planner` from `item`'s reset with `seed`; its success, steps and the expert's."""
    episode = FAMILY.episode(setup, item, seed, max_steps=None, noisy=False)
    if gait:
        episode.tracking = GaitTracking
    try:
        planner.solve(episode, np.random.default_rng(seed))
    finally:
        episode.close()
    return {"success": bool(episode.success), "steps": int(episode.steps),
            "expert_steps": int(FAMILY.physical_min(setup, episode))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="antmaze-giant")
    p.add_argument("--planner", default="distributed")
    p.add_argument("--tasks", default="1-5")
    p.add_argument("--seeds", default="0-2")
    args = p.parse_args()
    settings = PlannerSettings()
    setup = FAMILY.load(args.env, settings, {})
    items = FAMILY.items(setup, ItemSpec(tasks=tuple(int_list(args.tasks))))
    rows = []
    for name in args.planner.split(","):
        planner = make_composer(name, setup, settings, RuntimeOptions(backend="inprocess"))
        for item in items:
            for seed in int_list(args.seeds):
                for arm in ("learned", "gait"):
                    r = {"env": setup.name, "planner": name, "item": FAMILY.label(item), "seed": seed, "walker": arm,
                         **run(setup, planner, item, seed, arm == "gait")}
                    rows.append(r)
                    print(json.dumps(r), flush=True)
        planner.close()
    print(f"\n{'planner':12} {'walker':8} {'solved':>8} {'x expert (solved)':>18}")
    for name in args.planner.split(","):
        for arm in ("learned", "gait"):
            sel = [r for r in rows if r["planner"] == name and r["walker"] == arm]
            ok = [r for r in sel if r["success"]]
            ratio = np.mean([r["steps"] / r["expert_steps"] for r in ok]) if ok else float("nan")
            print(f"{name:12} {arm:8} {len(ok):>3} / {len(sel):<3} {ratio:>18.3f}")


if __name__ == "__main__":
    main()
