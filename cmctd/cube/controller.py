"""The cube worlds' low-level controller (`cmctd.planning.goal_controller`, learned from the play data)
judged in MuJoCo from held-out states of the play data."""

from __future__ import annotations

import numpy as np

from cmctd.cube.world import quiet_reset
from cmctd.errors import UserError
from cmctd.planning.goal_controller import GoalController, subgoal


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
