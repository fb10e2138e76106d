"""The ceiling every cube planner sits under: OGBench's own plan oracle, solving each evaluation task one
move at a time, handed as the plan to a controller, tracked from the task's reset in MuJoCo.

    python benchmarks/cube_tracking.py [--env cube-single,cube-double,cube-triple] [--tasks 1-5] [--seeds 0-2]
                                       [--noise 0] [--controller C.pt] [--out runs/bench/cube_tracking.json]

Evaluator side (it reads the env's privileged state: the cubes' poses and the goals): per task and seed,
a first env runs `CubePlanOracle` move by move — a top cube whose goal spot is free and supported goes to
its goal, lowest goal first (stacks bottom-up); when none can, a top cube in the way goes to a temporary
spot on the table clear of every goal and every cube (a swap) — and records the planned state
(`CubeWorld.plan_states`) of every step. A second env, reset the same way (`CubeEpisode`, the planners'
episode), has the controller track the recorded moves, one `follow` each, within the task's step limit.
Prints a line per run and per world (oracle solved, tracked to success) and writes JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from cmctd.cluster.commands.options import int_list
from cmctd.cube.episode import CubeEpisode
from cmctd.cube.family import FAMILY
from cmctd.cube.reward import CUBE_SIZE as SIZE
from cmctd.cube.reward import GOAL_TOLERANCE as SUCCESS
from cmctd.cube.world import CubeWorld, quiet_reset
from cmctd.planning.settings import PlannerSettings

#: Env steps an oracle move may take before it is cut off, and the most moves a task may need.
MOVE_STEPS = 400
#: A temporary spot keeps this far (xy, metres) from every goal and every cube.
CLEAR = 0.08


def cube_poses(info: dict, n: int) -> np.ndarray:
    return np.array([info[f"privileged/block_{i}_pos"] for i in range(n)])


def goals_of(env, n: int) -> np.ndarray:
    u = env.unwrapped
    return np.array([u._data.mocap_pos[u._cube_target_mocap_ids[i]] for i in range(n)])


def next_move(cubes: np.ndarray, goals: np.ndarray, rng: np.random.Generator, bounds) -> tuple[int, np.ndarray] | None:
    """The next (cube, target) of the move-by-move solution, None when every cube is at its goal."""
    n = len(cubes)
    done = np.linalg.norm(cubes - goals, axis=1) <= SUCCESS

    def on_top(i: int) -> bool:               # nothing rests on cube i
        return not any(j != i and cubes[j, 2] > cubes[i, 2] + 0.01 and np.linalg.norm(cubes[j, :2] - cubes[i, :2]) < SIZE
                       for j in range(n))

    def spot_ready(i: int) -> bool:           # goal i is free, and supported if it is up in a stack
        g = goals[i]
        occupied = any(j != i and np.linalg.norm(cubes[j, :2] - g[:2]) < SIZE and abs(cubes[j, 2] - g[2]) < SIZE / 2
                       for j in range(n))
        if occupied:
            return False
        if g[2] < 0.03:
            return True
        return any(j != i and done[j] and np.linalg.norm(goals[j] - (g - [0, 0, SIZE])) < 0.01 for j in range(n))

    if done.all():
        return None
    ready = [i for i in range(n) if not done[i] and on_top(i) and spot_ready(i)]
    if ready:
        i = min(ready, key=lambda k: goals[k, 2])
        return i, goals[i]
    # blocked (a swap, or a cube resting where another must go): a top cube in the way to a free spot
    blockers = [j for j in range(n) if on_top(j) and (not done[j] or any(
        not done[i] and np.linalg.norm(cubes[j, :2] - goals[i, :2]) < SIZE for i in range(n)))]
    j = blockers[0] if blockers else int(np.flatnonzero(~done)[0])
    lo, hi = np.asarray(bounds[0])[:2], np.asarray(bounds[1])[:2]
    for _ in range(1000):
        xy = rng.uniform(lo, hi)
        if (np.linalg.norm(goals[:, :2] - xy, axis=1) >= CLEAR).all() and \
                (np.linalg.norm(cubes[:, :2] - xy, axis=1) >= CLEAR).all():
            return j, np.array([*xy, 0.02])
    raise RuntimeError("no free temporary spot on the table")


def oracle_moves(world: CubeWorld, task: int, seed: int, noise: float) -> tuple[list[np.ndarray], bool, int]:
    """The oracle's moves on (task, seed), each a planned-state sequence [T, D] from where the move
    starts; whether the oracle solved the task and its env steps."""
    from ogbench.manipspace.oracles.plan.cube_plan import CubePlanOracle

    env = world.make_env(max_episode_steps=10_000)
    saved = np.random.get_state()            # the oracle draws its keyframes from numpy's global generator
    np.random.seed(seed)
    try:
        ob, info = quiet_reset(env, seed=seed, options=dict(task_id=task))
        oracle = CubePlanOracle(env=env, noise=noise, noise_smoothing=0.5)
        goals, rng = goals_of(env, world.cubes), np.random.default_rng(seed)
        moves, steps, success = [], 0, False
        for _ in range(3 * world.cubes):
            move = next_move(cube_poses(info, world.cubes), goals, rng, env.unwrapped._object_sampling_bounds)
            if move is None:
                break
            cube, target = move
            plan_info = {**info, "privileged/target_block": cube, "privileged/target_block_pos": target,
                         "privileged/target_block_yaw": np.zeros(1)}
            oracle.reset(ob, plan_info)
            states = [world.plan_states(ob)]
            for _ in range(MOVE_STEPS):
                ob, _, _, _, info = env.step(oracle.select_action(ob, info))
                states.append(world.plan_states(ob))
                steps += 1
                success = bool(info.get("success", 0.0))
                if oracle.done:
                    break
            moves.append(np.array(states))
        return moves, success, steps
    finally:
        np.random.set_state(saved)
        env.close()


def track(world: CubeWorld, task: int, seed: int, controller, moves: list[np.ndarray],
          stack_controller=None) -> tuple[bool, int]:
    """The controller (and the stack controller for moves from or onto a stack) tracking the oracle's
    moves from the same reset, one `follow` per move."""
    episode = CubeEpisode(world, task, controller, seed=seed, stack_controller=stack_controller)
    episode.stop_misplaced = False          # no planner here to plan again: follow every move to its end
    try:
        for plan in moves:
            if episode.done:
                break
            episode.follow(plan)
        return episode.success, episode.steps
    finally:
        episode.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="cube-single,cube-double,cube-triple")
    ap.add_argument("--tasks", type=int_list, default=[1, 2, 3, 4, 5])
    ap.add_argument("--seeds", type=int_list, default=[0, 1, 2])
    ap.add_argument("--noise", type=float, default=0.0, help="the oracle's plan noise (OGBench's data: 0.1)")
    ap.add_argument("--controller", type=Path, default=None, help="controller checkpoint (default: the shipped one)")
    ap.add_argument("--stack-controller", type=Path, default=None,
                    help="the move search's controller for moves from or onto a stack (default: the shipped one; "
                         "'none': the controller for every move)")
    ap.add_argument("--whole-plans", action="store_true",
                    help="each world's own controller of whole configurations (default: the move controller, "
                         "applied cube-wise)")
    ap.add_argument("--out", type=Path, default=Path("runs/bench/cube_tracking.json"))
    args = ap.parse_args()
    rows, summary = [], []
    for env_name in args.env.split(","):
        setup = FAMILY.load(env_name, PlannerSettings(), {"controller": args.controller,
                                                          "stack_controller": args.stack_controller,
                                                          "whole_plans": args.whole_plans})
        world, controller, stacks = setup.world, setup.extras["controller"], setup.extras["stack_controller"]
        t0 = time.perf_counter()
        for task in args.tasks:
            for seed in args.seeds:
                moves, solved, oracle_steps = oracle_moves(world, task, seed, args.noise)
                tracked, steps = track(world, task, seed, controller, moves, stacks)
                rows.append({"env": env_name, "task": task, "seed": seed, "moves": len(moves), "oracle_solved": solved,
                             "oracle_steps": oracle_steps, "tracked": tracked, "tracked_steps": steps})
                print(json.dumps(rows[-1]), flush=True)
        mine = [r for r in rows if r["env"] == env_name]
        summary.append({"env": env_name, "runs": len(mine), "oracle_solved": sum(r["oracle_solved"] for r in mine),
                        "tracked": sum(r["tracked"] for r in mine),
                        "tracked_when_oracle_solved": sum(r["tracked"] and r["oracle_solved"] for r in mine),
                        "controller": controller.content_hash[:12],
                        "stack_controller": stacks.content_hash[:12] if stacks else None, "seconds": round(time.perf_counter() - t0, 1)})
    print(f"{'world':<16} {'runs':>4} {'oracle solved':>13} {'tracked':>8}  controller")
    for s in summary:
        print(f"{s['env']:<16} {s['runs']:>4} {s['oracle_solved']:>13} {s['tracked']:>8}  {s['controller']}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"command": " ".join(["python", *sys.argv]), "noise": args.noise,
                                    "summary": summary, "runs": rows}, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
