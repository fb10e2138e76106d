"""The cube worlds' low-level controller (`cmctd.planning.goal_controller`, learned from the play data)
judged in MuJoCo from held-out states of the play data, and what `train-controller` trains and judges."""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import numpy as np

from cmctd.artifacts import val_path
from cmctd.cube import data as play_data
from cmctd.cube.files import STACK_CONTROLLER
from cmctd.cube.world import CubeWorld, load_cube_world, quiet_reset
from cmctd.errors import UserError
from cmctd.planning.family import ControllerJudging, ControllerTask
from cmctd.planning.goal_controller import ControllerTraining, GoalController, subgoal


def evaluate_controller(controller: GoalController, data: dict[str, np.ndarray], starts: int = 200,
                        seed: int = 0, tolerance: float = 0.02, policy: str = "learned",
                        window: int | None = None) -> dict[str, float]:
    """From `starts` random states of held-out episodes (restored in MuJoCo from their qpos / qvel), track
    the states the data went through over the next `window` steps (default: the controller's horizon,
    one subgoal) by the tracking rule `subgoal`, and measure how close the effector and the cubes end to
    where the data ended (success: both within `tolerance`; `moving_*`: the starts at which a cube moves
    more than `tolerance` in the window, the part a planner needs the controller for). A long window
    (200: a plan) judges what execution asks of the controller. policy: 'learned' (the controller),
    'replay' (the data's own actions: what an exact tracker would do) or 'still' (zero actions: the floor)."""
    world = controller.world
    h = controller.config.horizon
    window = window or h
    obs, qpos, qvel, acts = data["observations"], data["qpos"], data["qvel"], data["actions"]
    ends = np.flatnonzero(data["terminals"])
    starts_of = np.r_[0, ends[:-1] + 1]
    if (ends - starts_of).min() <= window:
        raise UserError(f"a window of {window} steps is longer than the held-out episodes")
    rng = np.random.default_rng(seed)
    env = world.make_env(terminate_at_goal=False, mode="data_collection", max_episode_steps=100_000)
    quiet_reset(env, seed=seed)
    u = env.unwrapped
    eff_err, cube_err, moves = [], [], []
    for _ in range(starts):
        e = rng.integers(len(ends))
        t = int(rng.integers(starts_of[e], ends[e] - window))
        u.set_state(qpos[t].astype(np.float64), qvel[t].astype(np.float64))
        ob = u.compute_observation()
        plan = world.plan_states(obs[t: t + window + 1])
        goal = plan[-1]
        moves.append(max(float(np.linalg.norm(goal[world.cube_dims(i)] - plan[0][world.cube_dims(i)]))
                         for i in range(world.cubes)) > tolerance)
        for k in range(window):
            if policy == "learned":
                ahead, togo = subgoal(k, len(plan), h)
                a = controller.act(ob[None], plan[ahead][None], togo)[0]
            elif policy == "replay":
                a = acts[t + k]
            else:
                a = np.zeros(controller.config.action_dim)
            ob, *_ = env.step(np.clip(a, -1, 1))
        now = world.plan_states(ob)
        eff_err.append(float(np.linalg.norm(now[:3] - goal[:3])))
        cube_err.append(max(float(np.linalg.norm(now[world.cube_dims(i)] - goal[world.cube_dims(i)]))
                            for i in range(world.cubes)))
    env.close()
    eff, cube, moves = np.array(eff_err), np.array(cube_err), np.array(moves)
    ok = (eff <= tolerance) & (cube <= tolerance)
    return {"policy": policy, "starts": starts, "horizon": h, "window": window, "tolerance_m": tolerance,
            "effector_error_median_m": float(np.median(eff)), "cube_error_median_m": float(np.median(cube)),
            "success_pct": float(100 * ok.mean()),
            "moving_starts": int(moves.sum()),
            "moving_success_pct": float(100 * ok[moves].mean()) if moves.any() else float("nan")}


#: The judge's policies: the controller, the data's own actions (an exact tracker) and zero actions (the floor).
POLICIES = ("learned", "replay", "still")
#: The judge's default success radius in metres.
JUDGE_TOLERANCE = 0.02


def controller_task(world: CubeWorld, dataset: Path | None, arm_frame: bool = False,
                    shares_of: str | None = None) -> ControllerTask:
    """A cube world's controller for `train-controller`: trained on its play data, judged from held-out
    states of it (`evaluate_controller`). With `shares_of`, a cube-wise controller trained on every cube's
    share of that multi-cube world's play data (`cube_share_episodes`), written where the move search
    looks for its stack controller and judged by the oracle's moves tracked cube-wise
    (`benchmarks/cube_tracking.py`: the source world's states cannot be restored in the smaller env that
    `evaluate_controller` runs)."""
    flags = " --arm-frame" if arm_frame else ""
    steps = ControllerTraining().steps
    if shares_of is not None:
        source = load_cube_world(shares_of)
        if world.cubes not in (1, 2) or source.cubes <= world.cubes:
            raise UserError(f"--shares-of trains a cube-wise controller on a world with more cubes: use --env "
                            f"cube-single --shares-of cube-double|cube-triple|cube-quadruple, or --env cube-double "
                            f"--shares-of cube-triple|cube-quadruple")
        path = dataset or play_data.default_path(source)
        return ControllerTask(world, STACK_CONTROLLER, steps, lambda: cube_share_episodes(world, source, path),
                              None, {"arm_frame": arm_frame}, f" --shares-of {source.name}" + flags, (source.name,),
                              note="judge it: python benchmarks/cube_tracking.py --env cube-triple,cube-quadruple "
                                   "--controller {out}")
    path = dataset or play_data.default_path(world)
    val = play_data.load_play(val_path(path), world)

    def episodes() -> tuple:
        train = play_data.load_play(path, world)
        return tuple(play_data.episodes(d, k) for d in (train, val) for k in ("observations", "actions"))

    def judge(controller: GoalController, judging: ControllerJudging) -> Iterator[dict]:
        for policy in POLICIES:
            yield {"env": world.name, **evaluate_controller(
                controller, val, starts=judging.starts, seed=judging.seed, policy=policy, window=judging.window,
                tolerance=judging.tolerance or JUDGE_TOLERANCE)}

    return ControllerTask(world, f"{world.name}-controller", steps, episodes, judge, {"arm_frame": arm_frame}, flags)


def cube_share_episodes(world: CubeWorld, source: CubeWorld, path: Path) -> tuple:
    """(train observations, actions, validation observations, actions) of every cube's share of `source`'s
    play data (`path` and its validation split) as `world` (one or two cubes) sees it: the arm and cube i
    (and the cube nearest it), `CubeWorld.cube_view`, as execution shows them."""
    parts = []
    for p in (path, val_path(path)):
        d = play_data.load_play(p, source)
        obs, acts = play_data.episodes(d, "observations"), play_data.episodes(d, "actions")
        views = [source.cube_view(obs, None, i, world.cubes)[0] for i in range(source.cubes)]
        parts += [np.concatenate(views), np.concatenate([acts] * source.cubes)]
    return tuple(parts)
