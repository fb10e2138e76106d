"""The ceiling every cube planner sits under: OGBench's own plan oracle, solving each evaluation task one
move at a time, handed as the plan to a controller, tracked from the task's reset in MuJoCo.

    python benchmarks/cube_tracking.py [--env cube-single,cube-double,cube-triple] [--tasks 1-5] [--seeds 0-2]
                                       [--noise 0] [--controller C.pt] [--out runs/bench/cube_tracking.json]

Evaluator side (it reads the env's privileged state: the cubes' poses and the goals): per task and seed,
a first env runs `CubePlanOracle` move by move — a top cube whose goal spot is free and supported goes to
its goal (up a stack: onto the cube standing under it), lowest goal first (stacks bottom-up); when none
can, a top cube in the way of another's goal goes to a temporary spot on the table clear of every goal
and every cube (a swap) — and records the planned state
(`CubeWorld.plan_states`) of every step. A second env, reset the same way (`CubeEpisode`, the planners'
episode), has the controller track the recorded moves, one `follow` each, within the task's step limit
("tracked"). The oracle's moves are recorded from its own env, so a cube the controller knocked aside is
still where the next recorded move expects it; a move search plans each move from the real state. So a
second run ("replanned") has the oracle plan each move from the state the controller left (copied into
the oracle's env) and the controller track it, as the move search runs its moves, while steps remain.
Prints a line per run and per world (oracle solved, tracked to success, replanned to success) and writes
JSON.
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
from cmctd.cube.moves import clear, in_the_way, movable
from cmctd.cube.reward import CUBE_SIZE as SIZE
from cmctd.cube.reward import GOAL_TOLERANCE as SUCCESS
from cmctd.cube.reward import TABLE_Z
from cmctd.cube.world import CubeWorld, quiet_reset
from cmctd.planning.settings import PlannerSettings

#: Env steps an oracle move may take before it is cut off; moves a task may take, per cube.
MOVE_STEPS = 400
MOVES_PER_CUBE = 3
#: A temporary spot keeps this far (xy, metres) from every goal and every cube.
CLEAR = 0.08


def cube_poses(info: dict, n: int) -> np.ndarray:
    return np.array([info[f"privileged/block_{i}_pos"] for i in range(n)])


def goals_of(env, n: int) -> np.ndarray:
    u = env.unwrapped
    return np.array([u._data.mocap_pos[u._cube_target_mocap_ids[i]] for i in range(n)])


def spot_for(cubes: np.ndarray, i: int, goal: np.ndarray) -> np.ndarray | None:
    """Where cube i goes for its goal now: the goal on the table if it is clear; a goal up in a stack on
    the top of the cube really standing under it (one placed a centimetre or two off its own goal carries
    the next there, or it falls off); None if not yet possible."""
    if goal[2] < TABLE_Z + SIZE / 2:
        return goal if clear(cubes, i, goal) else None
    for j in range(len(cubes)):
        top = cubes[j] + [0.0, 0.0, SIZE]
        if j != i and abs(top[2] - goal[2]) < SIZE / 4 and np.linalg.norm(top[:2] - goal[:2]) < SUCCESS \
                and clear(cubes, i, top):
            return top
    return None


def next_move(cubes: np.ndarray, goals: np.ndarray, rng: np.random.Generator, bounds) -> tuple[int, np.ndarray] | None:
    """The next (cube, target) of the move-by-move solution, None when every cube is at its goal: a
    graspable cube whose goal spot is ready (`spot_for`), lowest goal first; else a graspable cube in the
    way of another's goal (`in_the_way`, the move search's rule; else any unsolved graspable one) to a
    random temporary spot."""
    open_ = np.linalg.norm(cubes - goals, axis=1) > SUCCESS
    if not open_.any():
        return None
    free = movable(cubes)
    ready = [(goals[i, 2], int(i), spot) for i in np.flatnonzero(open_ & free)
             if (spot := spot_for(cubes, int(i), goals[i])) is not None]
    if ready:
        _, i, spot = min(ready, key=lambda r: (r[0], r[1]))
        return i, spot
    blockers = np.flatnonzero(free & in_the_way(cubes, goals, open_))
    if not len(blockers):
        blockers = np.flatnonzero(open_ & free)
    j = int(blockers[0])
    lo, hi = np.asarray(bounds[0])[:2], np.asarray(bounds[1])[:2]
    for _ in range(1000):
        xy = rng.uniform(lo, hi)
        if (np.linalg.norm(goals[:, :2] - xy, axis=1) >= CLEAR).all() and \
                (np.linalg.norm(cubes[:, :2] - xy, axis=1) >= CLEAR).all():
            return j, np.array([*xy, TABLE_Z])
    raise RuntimeError("no free temporary spot on the table")


class MoveOracle:
    """OGBench's `CubePlanOracle` in an env of its own, reset like the task's, planning one move at a time
    (`next_move`) from the state it is in, or from a state copied into it (`plan_from`). The oracle draws
    its keyframes from numpy's global generator: it is seeded with `seed` until `close`, which puts the
    generator back as it was."""

    def __init__(self, world: CubeWorld, task: int, seed: int, noise: float):
        from ogbench.manipspace.oracles.plan.cube_plan import CubePlanOracle

        self._saved = np.random.get_state()
        np.random.seed(seed)
        self.world = world
        self.env = world.make_env(max_episode_steps=100_000)
        self.ob, self.info = quiet_reset(self.env, seed=seed, options=dict(task_id=task))
        self.oracle = CubePlanOracle(env=self.env, noise=noise, noise_smoothing=0.5)
        self.goals, self.rng = goals_of(self.env, world.cubes), np.random.default_rng(seed)
        self.steps, self.success = 0, False

    def plan_from(self, env) -> None:
        """Put this env in `env`'s physical state (the arm, the gripper and every cube)."""
        u, there = self.env.unwrapped, env.unwrapped
        u.set_state(there._data.qpos.copy(), there._data.qvel.copy())
        u._data.ctrl[:] = there._data.ctrl
        self.ob, self.info = u.compute_observation(), u.compute_ob_info()

    def move(self) -> np.ndarray | None:
        """The next move from the current state, run to its end here: its planned states [T, D] from where
        it starts; None when every cube is at its goal."""
        move = next_move(cube_poses(self.info, self.world.cubes), self.goals, self.rng,
                         self.env.unwrapped._object_sampling_bounds)
        if move is None:
            return None
        cube, target = move
        self.oracle.reset(self.ob, {**self.info, "privileged/target_block": cube, "privileged/target_block_pos": target,
                                    "privileged/target_block_yaw": np.zeros(1)})
        states = [self.world.plan_states(self.ob)]
        for _ in range(MOVE_STEPS):
            self.ob, _, _, _, self.info = self.env.step(self.oracle.select_action(self.ob, self.info))
            states.append(self.world.plan_states(self.ob))
            self.steps += 1
            self.success = bool(self.info.get("success", 0.0))
            if self.oracle.done:
                break
        return np.array(states)

    def close(self) -> None:
        self.env.close()
        np.random.set_state(self._saved)


def oracle_moves(world: CubeWorld, task: int, seed: int, noise: float) -> tuple[list[np.ndarray], bool, int]:
    """The oracle's moves on (task, seed), each a planned-state sequence [T, D] from where the move
    starts; whether the oracle solved the task and its env steps."""
    oracle = MoveOracle(world, task, seed, noise)
    try:
        moves = []
        for _ in range(MOVES_PER_CUBE * world.cubes):
            plan = oracle.move()
            if plan is None:
                break
            moves.append(plan)
        return moves, oracle.success, oracle.steps
    finally:
        oracle.close()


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


def track_replanned(world: CubeWorld, task: int, seed: int, controller, noise: float,
                    stack_controller=None) -> tuple[int, bool, int]:
    """As a move search runs: each move planned by the oracle from the real state the controller left
    (copied into the oracle's env), then tracked, while steps remain. (moves, tracked, steps)."""
    oracle = MoveOracle(world, task, seed, noise)
    episode = CubeEpisode(world, task, controller, seed=seed, stack_controller=stack_controller)
    try:
        moves = 0
        while not episode.done and moves < MOVES_PER_CUBE * world.cubes:
            oracle.plan_from(episode.env)
            plan = oracle.move()
            if plan is None:
                break
            episode.follow(plan)
            moves += 1
        return moves, episode.success, episode.steps
    finally:
        oracle.close()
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
                again, replanned, replanned_steps = track_replanned(world, task, seed, controller, args.noise, stacks)
                rows.append({"env": env_name, "task": task, "seed": seed, "moves": len(moves), "oracle_solved": solved,
                             "oracle_steps": oracle_steps, "tracked": tracked, "tracked_steps": steps,
                             "replanned_moves": again, "replanned": replanned, "replanned_steps": replanned_steps})
                print(json.dumps(rows[-1]), flush=True)
        mine = [r for r in rows if r["env"] == env_name]
        summary.append({"env": env_name, "runs": len(mine), "oracle_solved": sum(r["oracle_solved"] for r in mine),
                        "tracked": sum(r["tracked"] for r in mine),
                        "tracked_when_oracle_solved": sum(r["tracked"] and r["oracle_solved"] for r in mine),
                        "replanned": sum(r["replanned"] for r in mine),
                        "per_task": {t: [sum(r["tracked"] for r in mine if r["task"] == t),
                                         sum(r["replanned"] for r in mine if r["task"] == t)] for t in args.tasks},
                        "controller": controller.content_hash[:12],
                        "stack_controller": stacks.content_hash[:12] if stacks else None, "seconds": round(time.perf_counter() - t0, 1)})
    print(f"{'world':<16} {'runs':>4} {'oracle solved':>13} {'tracked':>8} {'replanned':>9}  controller")
    for s in summary:
        print(f"{s['env']:<16} {s['runs']:>4} {s['oracle_solved']:>13} {s['tracked']:>8} {s['replanned']:>9}  "
              f"{s['controller']}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"command": " ".join(["python", *sys.argv]), "noise": args.noise,
                                    "summary": summary, "runs": rows}, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
