"""The ant's low-level controller (`cmctd.planning.goal_controller`, trained on the navigate data) judged
in MuJoCo from held-out dataset states, by the same tracking rule that executes plans
(`cmctd.antmaze.episode.SubgoalTracking`: the planned xy 10 steps ahead, every step).

From a held-out state (restored from its qpos / qvel) the data's own next `window` xy positions are the
plan: `window` 10 is one subgoal, 200 a held-out path tracked with a subgoal every 10 steps. Success: the
ant ends within `tolerance` (0.5, the env's success radius) of the plan's last point, within the
tracking's limit (the plan's steps and 20 more; `in_window_pct`: within the plan's steps). A tracking
ends once the ant is that close to the plan's end, so `error_median` is the error where it stopped. Wall-side starts (within 1 m of a wall block) and turning
ones (the data's path turns by over 45° in the window) are reported apart, as the issue asks.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import numpy as np

from cmctd.antmaze import data as ant_data
from cmctd.antmaze.episode import AntEpisode
from cmctd.antmaze.world import AntWorld
from cmctd.artifacts import val_path
from cmctd.errors import UserError
from cmctd.planning.episode import Tracking
from cmctd.planning.family import ControllerJudging, ControllerTask
from cmctd.planning.goal_controller import GoalController
from cmctd.pointmaze.world import task_query

WALL_SIDE = 1.0
TURN = np.deg2rad(45.0)
#: The ant controllers' training length (`train-controller`'s default for the ant mazes): 60 000 steps
#: tracked held-out 200-step paths 98 / 99 % on large / giant, 20 000 steps 97 / 92 % (docs/antmaze.md).
TRAINING_STEPS = 60_000


class Replay:
    """A tracking that plays recorded actions (the judge's exactness check) or none (its floor)."""

    def __init__(self, episode: AntEpisode, actions: np.ndarray | None, limit: int):
        self.episode, self.actions, self.limit, self.taken = episode, actions, limit, 0

    def action(self) -> np.ndarray:
        a = self.actions[min(self.taken, len(self.actions) - 1)] if self.actions is not None else np.zeros(8)
        self.taken += 1
        return np.asarray(a, dtype=np.float64)

    def observe(self, ob: np.ndarray, terminated: bool) -> bool:
        self.episode.record(ob)
        return self.taken >= len(self.actions) if self.actions is not None else False


def judge_controller(ant: AntWorld, controller: GoalController, data: dict[str, np.ndarray], steps: int,
                     starts: int = 200, window: int = 10, seed: int = 0, tolerance: float | None = None,
                     policy: str = "learned") -> dict:
    """Track the data's next `window` positions from `starts` random held-out states of episodes of
    `steps` steps (policy 'learned', 'replay': the data's actions, 'still': zero actions)."""
    obs, qpos, qvel, acts = data["observations"], data["qpos"], data["qvel"], data["actions"]
    if window >= steps:
        raise UserError(f"a window of {window} steps is longer than the held-out episodes ({steps} steps)")
    tolerance = tolerance or ant.world.goal_tolerance
    g = ant.world.geometry
    rng = np.random.default_rng(seed)
    episode = AntEpisode(ant, task_query(ant.world, 1), controller, max_steps=10 ** 9)
    errors, wall_side, turning, used = [], [], [], []
    try:
        for _ in range(starts):
            e = int(rng.integers(len(obs) // steps))
            t = e * steps + int(rng.integers(0, steps - window))
            episode.restore(qpos[t], qvel[t])
            plan = obs[t: t + window + 1, :2].astype(np.float64)
            tracking = None
            if policy != "learned":
                tracking = Replay(episode, acts[t: t + window] if policy == "replay" else None, window)
            before = episode.steps
            episode.follow(plan, tracking=tracking)
            used.append(episode.steps - before)
            errors.append(float(np.linalg.norm(episode.path[-1] - plan[-1])))
            wall_side.append(float(g.wall_clearance(plan[0])) < WALL_SIDE)
            heading = np.diff(plan[:: max(1, window // 4)], axis=0)
            angles = np.arctan2(heading[:, 1], heading[:, 0])
            turning.append(bool(len(angles) > 1 and np.abs(np.angle(np.exp(1j * (angles[-1] - angles[0])))) > TURN))
    finally:
        episode.close()
    err, wall_side, turning = np.array(errors), np.array(wall_side), np.array(turning)
    ok = err <= tolerance
    in_time = ok & (np.array(used) <= window)
    share = lambda m: float(100 * ok[m].mean()) if m.any() else float("nan")  # noqa: E731
    return {"policy": policy, "starts": starts, "window": window, "tolerance": tolerance,
            "success_pct": float(100 * ok.mean()), "in_window_pct": float(100 * in_time.mean()),
            "error_median": float(np.median(err)),
            "wall_side_starts": int(wall_side.sum()), "wall_side_success_pct": share(wall_side),
            "turning_starts": int(turning.sum()), "turning_success_pct": share(turning),
            "median_steps": float(np.median(used))}


#: The judge's (window, share of the held-out starts): one subgoal, and a 200-step path.
JUDGE_WINDOWS = ((10, 1), (200, 2))
#: The judge's policies: the controller, the data's own actions and zero actions.
POLICIES = ("learned", "replay", "still")


def controller_task(ant: AntWorld, dataset: Path | None, navigate_only: bool = False,
                    stitch_dataset: Path | None = None) -> ControllerTask:
    """An ant maze's controller for `train-controller`: trained on the navigate and stitch data (OGBench's
    `ob[2:]` and the offset to an xy subgoal up to 10 steps ahead; `navigate_only`: the paper's navigate
    data alone), judged on one-subgoal windows and 200-step held-out navigate paths (`judge_controller`)."""
    steps = ant_data.sizes(ant, "navigate")[1]
    path = dataset or ant_data.default_path(ant, "navigate")
    val = ant_data.load_ant(val_path(path), ant, "navigate")
    kinds = ["navigate"] if navigate_only else ["navigate", "stitch"]

    def episodes() -> tuple:
        files = {"navigate": path, "stitch": stitch_dataset or ant_data.default_path(ant, "stitch")}
        train = [ant_data.load_ant(files[k], ant, k) for k in kinds]
        held_out = [val] + [ant_data.load_ant(val_path(files[k]), ant, k) for k in kinds[1:]]
        return ant_data.controller_episodes(ant, train, kinds) + ant_data.controller_episodes(ant, held_out, kinds)

    def judge(controller: GoalController, judging: ControllerJudging) -> Iterator[dict]:
        for window, share in ((judging.window, 1),) if judging.window else JUDGE_WINDOWS:
            for policy in POLICIES:
                yield {"env": ant.name, **judge_controller(
                    ant, controller, val, steps, starts=max(1, judging.starts // share), window=window,
                    seed=judging.seed, tolerance=judging.tolerance, policy=policy)}

    return ControllerTask(ant, f"{ant.name}-controller", TRAINING_STEPS, episodes, judge,
                          flags=" --navigate-only" if navigate_only else "", data=tuple(kinds))
