"""The move planner's one-move checks (issue 26, item 3; evaluator side): from the states OGBench's
oracle passes through on each task, how good are the move planner's candidates for the oracle's next
move, and does the best one, tracked from the real state, put the cube where it should go?

    python benchmarks/cube_moves.py [--env cube-double,cube-triple,cube-quadruple] [--tasks 1-5]
                                    [--seeds 0-1] [--candidates 30] [--checkpoint MOVES.pt] [--guidance-set 1,2,4]
                                    [--stack-controller C.pt] [--no-place] [--out runs/bench/cube_moves.json]

For every move of the oracle's move-by-move solution (`cube_tracking.oracle_moves`) a fresh episode
tracks the oracle's earlier moves with the shipped move controller, then, from the real state reached,
asks the move objective (`cmctd.cube.moves.MoveObjective`) for `--candidates` plans moving the
oracle's cube to where the oracle put it. Per candidate: the effector held within 1 cm of the cube for
at least 5 steps before the lift, put down within 2 cm of the target, valid (every plausibility test);
then the best candidate is followed to its end (past the env's success, which fires while the task's last
cube is still in the gripper) and the real cube's distance to the target measured (within 2 cm: placed). Where the candidates go: the share that lift the cube at all, that put it down, and how far
from the target those put it (median). The earlier moves are the oracle's recorded ones, so a cube the
controller left off them changes the scene of every later move: `scene_off_m` is how far the real start
is from the oracle's, and "clean" moves are those within 1 cm of it. The oracle reads the env's privileged state; the planner and the controller do not.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from cube_tracking import oracle_moves  # noqa: E402

from cmctd.cluster.commands.options import float_list, int_list  # noqa: E402

from cmctd.cube.episode import CubeEpisode  # noqa: E402
from cmctd.cube.family import FAMILY  # noqa: E402
from cmctd.cube.moves import Move  # noqa: E402
from cmctd.cube.reward import CUBE_SIZE, TABLE_Z, fast  # noqa: E402
from cmctd.diffusion.sampler import sample_one  # noqa: E402
from cmctd.planning.registry import search_spec  # noqa: E402
from cmctd.planning.settings import PlannerSettings  # noqa: E402
from cmctd.diffusion.model_server import ModelServer  # noqa: E402

PLACED = 0.02
HOLD, HOLD_STEPS = 0.01, 5
SCENE = 0.01        # a move's start counts as the oracle's when every cube is within this of the oracle's


def held_before_lift(plan: np.ndarray, dims: slice) -> bool:
    """Whether the effector stays within `HOLD` of the cube for `HOLD_STEPS` steps right before the lift."""
    carried = fast(plan[None, :, None, dims])[0, :, 0]
    if not carried.any():
        return False
    lift = int(carried.argmax())
    near = np.linalg.norm(plan[:lift, :3] - plan[:lift, dims], axis=-1) <= HOLD
    return lift >= HOLD_STEPS and bool(near[lift - HOLD_STEPS:].all())


def check_move(setup, server, task: int, seed: int, moves: list[np.ndarray], index: int, candidates: int,
               rng: np.random.Generator, settings: PlannerSettings = PlannerSettings()) -> dict:
    world = setup.world
    episode = CubeEpisode(world, task, setup.extras["controller"], seed=seed,
                          stack_controller=setup.extras.get("stack_controller"))
    try:
        for plan in moves[:index]:
            episode.follow(plan)
        oracle = moves[index]
        shift = [np.linalg.norm(oracle[-1, world.cube_dims(i)] - oracle[0, world.cube_dims(i)]) for i in range(world.cubes)]
        cube = int(np.argmax(shift))
        dims = world.cube_dims(cube)
        target = oracle[-1, dims].copy()        # where the oracle put it, at its resting height (table or stack)
        target[2] = TABLE_Z + CUBE_SIZE * max(0, round((target[2] - TABLE_Z) / CUBE_SIZE))
        spec = replace(search_spec(setup, settings), target=tuple(map(float, episode.target)))
        objective = setup.knowledge.objective(spec)
        history = np.asarray(episode.states[-(server.frame_stack + 1):])
        scene_off = float(np.abs(world.state_cubes(history[-1]) - world.state_cubes(oracle[0])).max())
        request = objective.move_request(history, [Move(cube, tuple(map(float, target)), True)], candidates)
        rows = np.arange(candidates)
        plans = objective.world_plans(sample_one(server, request, int(rng.integers(2**63 - 1)), spec.ddim_steps),
                                      request)
        scores = objective.score(plans, request)
        held = np.array([held_before_lift(p, dims) for p in plans])
        lifted = fast(plans[:, :, None, dims])[:, :, 0].any(axis=1)
        down = objective.placements(plans, request.cube)                  # where the cube is first put down
        off = np.linalg.norm(plans[rows, np.maximum(down, 0)][:, dims] - target, axis=-1)[down >= 0]
        end = scores.end
        there = np.linalg.norm(plans[rows, end][:, dims] - target, axis=-1) <= PLACED
        row = {"task": task, "seed": seed, "move": index, "cube": cube, "candidates": candidates,
               "held_pct": float(100 * held.mean()), "placed_pct": float(100 * (there & (scores.end >= 0)).mean()),
               "valid_pct": float(100 * scores.valid.mean()),
               "all_three_pct": float(100 * (held & there & scores.valid).mean()),
               "lifted_pct": float(100 * lifted.mean()), "put_down_pct": float(100 * (down >= 0).mean()),
               "put_down_off_m": round(float(np.median(off)), 4) if len(off) else None,
               "scene_off_m": round(scene_off, 4)}
        if scores.valid.any():
            best = int(np.argmax(scores.ranking_key()))
            episode.follow(scores.kept(plans, best), through_success=True)
            error = float(np.linalg.norm(episode.states[-1][dims] - target))
            row.update(tracked=True, tracked_error_m=round(error, 4), tracked_placed=error <= PLACED)
        else:
            row.update(tracked=False, tracked_placed=False)
        return row
    finally:
        episode.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", default="cube-double,cube-triple,cube-quadruple")
    ap.add_argument("--tasks", type=int_list, default=[1, 2, 3, 4, 5])
    ap.add_argument("--seeds", type=int_list, default=[0, 1])
    ap.add_argument("--candidates", type=int, default=30)
    ap.add_argument("--checkpoint", type=Path, default=None, help="move planner (default: the shipped one)")
    ap.add_argument("--stack-controller", type=Path, default=None, help="stack controller (default: the shipped one)")
    ap.add_argument("--guidance-set", type=float_list, default=None,
                    help="guidance scales, comma-separated (default: the cube worlds' set)")
    ap.add_argument("--no-place", action="store_true", help="sample without the place rule (the ablation)")
    ap.add_argument("--out", type=Path, default=Path("runs/bench/cube_moves.json"))
    args = ap.parse_args()
    rows, summary = [], []
    settings = PlannerSettings(checkpoint=args.checkpoint, guidance_set=args.guidance_set)
    for env_name in args.env.split(","):
        setup = FAMILY.load(env_name, settings,
                            {"stack_controller": args.stack_controller, "no_place": args.no_place})
        server = ModelServer(setup.model)
        t0 = time.perf_counter()
        mine = []
        for task in args.tasks:
            for seed in args.seeds:
                moves, _, _ = oracle_moves(setup.world, task, seed, 0.0)
                rng = np.random.default_rng(seed)
                for index in range(len(moves)):
                    row = {"env": env_name, **check_move(setup, server, task, seed, moves, index, args.candidates, rng, settings)}
                    mine.append(row)
                    print(json.dumps(row), flush=True)
        rows += mine
        clean = [r for r in mine if r["scene_off_m"] <= SCENE]    # from the scene the oracle left (within 1 cm)
        summary.append({"env": env_name, "moves": len(mine),
                        **{k: round(float(np.mean([r[k] for r in mine])), 1)
                           for k in ("held_pct", "placed_pct", "valid_pct", "all_three_pct", "lifted_pct",
                                     "put_down_pct")},
                        "put_down_off_m": round(float(np.median([r["put_down_off_m"] for r in mine
                                                                 if r["put_down_off_m"] is not None] or [np.nan])), 3),
                        "tracked_placed_pct": round(100 * float(np.mean([r["tracked_placed"] for r in mine])), 1),
                        "clean_moves": len(clean),
                        "tracked_placed_clean_pct": round(100 * float(np.mean([r["tracked_placed"] for r in clean]
                                                                              or [np.nan])), 1),
                        "seconds": round(time.perf_counter() - t0, 1)})
    print(f"{'world':<16} {'moves':>5} {'held':>6} {'placed':>7} {'valid':>6} {'all 3':>6} {'tracked':>8} "
          f"{'lifted':>7} {'put down':>9} {'off (m)':>8} {'clean: moves, tracked':>22}")
    for s in summary:
        print(f"{s['env']:<16} {s['moves']:>5} {s['held_pct']:>5.1f}% {s['placed_pct']:>6.1f}% {s['valid_pct']:>5.1f}% "
              f"{s['all_three_pct']:>5.1f}% {s['tracked_placed_pct']:>7.1f}% {s['lifted_pct']:>6.1f}% "
              f"{s['put_down_pct']:>8.1f}% {s['put_down_off_m']:>8.3f} {s['clean_moves']:>13} {s['tracked_placed_clean_pct']:>7.1f}%")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"command": "python benchmarks/cube_moves.py " + " ".join(sys.argv[1:]),
                                    "summary": summary, "moves": rows}, indent=1))


if __name__ == "__main__":
    main()
