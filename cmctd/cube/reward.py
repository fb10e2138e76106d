"""The cube plan reward (paper, appendix on robot arm manipulation; after MCTD): a plan of cube positions
is physically implausible, reward 0, if it

1. moves several cubes at once,
2. leaves a cube in mid-air: at rest, not on the table nor on another cube, and not the cube that moved
   last (which is in the gripper until it moves again or another cube does),
3. makes two cubes overlap (a collision),
4. moves a cube that has another cube on top of it (a grasp of an obstructed cube), or
5. (when the plan has the effector's positions) moves a cube while the effector stays away from it for
   `CubeRules.window` steps (a cube cannot move by itself: without this test a guided plan drags the
   cube to its goal and leaves the arm behind, which no controller can execute);

judged from the plan's own states alone ([T, cubes, 3] world xyz in metres, and the effector's [T, 3]),
so a planner needs nothing but what it planned. Otherwise the reward is (H - t) / H at the first step t at which the target cube is
within `tolerance` of its goal (OGBench counts a cube placed within 0.04 m), 0 if it never gets there.
Scores come back as `cmctd.search.reward.PlanScores`, the record the search tree ranks candidates by.

"Moving" is net displacement over a short window, not a single step, so the few-millimetre jitter of a
sampled plan's resting cubes does not count as motion.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from cmctd.search.reward import PlanScores

#: OGBench's cubes: 4 cm on a side, resting on the table at z = 0.02.
CUBE_SIZE = 0.04
TABLE_Z = 0.02
#: OGBench's success distance of a cube to its goal.
GOAL_TOLERANCE = 0.04
#: A cube moved by a plan must be lifted at least this far (metres) above where the plan found it: a slide
#: is no move (no controller pushes a cube into place; sliding arrivals were 7 of the 11 false "reached"
#: searches on cube-double).
LIFT = 0.02


def lifted(z: np.ndarray) -> np.ndarray:
    """[B, T, ...]: whether each cube of heights [B, T, ...] has been `LIFT` above its first height by then."""
    return np.maximum.accumulate(z - z[:, :1], axis=1) >= LIFT


@dataclass(frozen=True)
class CubeRules:
    """Thresholds of the four tests, in metres. move: net displacement over `window` steps above which a
    cube is moving; several: the displacement each of two cubes must exceed to count as moved together
    (the gripper's fingers nudge a neighbouring cube by 1-1.5 cm when they close beside it: measured on
    the oracle's play data); rest: how far off a support height a resting cube may sit; overlap: centre distance
    under which two cubes collide; stack_xy: horizontal offset within which a cube stands on another;
    reach: how far from the effector a cube may move (for `window` steps in a row), counting only steps at
    which it also travels faster than `slide` per step (over two steps; a released cube's last
    centimetre as it settles is slower): on the oracle's play data a moving cube is within 1.4 / 6.2 cm
    of the effector 99 % of the time on single / double, and this test flags 0 / 0.09 % of its 200-step
    windows (`cmctd-cluster dataset --env ENV --stats`; 0.06 / 2.8 % without the speed condition)."""

    move: float = 0.01
    several: float = 0.025
    window: int = 10
    rest: float = 0.012
    overlap: float = 0.8 * CUBE_SIZE
    stack_xy: float = 0.5 * CUBE_SIZE
    reach: float = 0.05
    slide: float = 0.003


def moving(plans: np.ndarray, rules: CubeRules = CubeRules(), threshold: float | None = None) -> np.ndarray:
    """[B, T, cubes]: whether each cube is moving at each step: its displacement over the window around
    the step exceeds `threshold` (default `rules.move`)."""
    t = plans.shape[1]
    w = min(rules.window, t - 1)
    ahead = np.minimum(np.arange(t) + w // 2 + w % 2, t - 1)
    behind = np.maximum(np.arange(t) - w // 2, 0)
    shift = np.linalg.norm(plans[:, ahead] - plans[:, behind], axis=-1)
    return shift > (rules.move if threshold is None else threshold)


def fast(plans: np.ndarray, rules: CubeRules = CubeRules()) -> np.ndarray:
    """[B, T, cubes]: whether each cube travels faster than `rules.slide` per step (over two steps):
    carried, not settling."""
    return moving(plans, replace(rules, window=2), 2 * rules.slide)


def stands_on(states: np.ndarray, rules: CubeRules = CubeRules()) -> np.ndarray:
    """[..., i, j]: whether cube i stands on cube j (states [..., cubes, 3])."""
    z = states[..., 2]
    xy = states[..., :2]
    near = np.linalg.norm(xy[..., :, None, :] - xy[..., None, :, :], axis=-1) <= rules.stack_xy
    above = np.abs((z[..., :, None] - z[..., None, :]) - CUBE_SIZE) <= rules.rest
    return near & above & ~np.eye(states.shape[-2], dtype=bool)


def supported(states: np.ndarray, rules: CubeRules = CubeRules()) -> np.ndarray:
    """[..., cubes]: whether each cube rests on the table or on another cube (states [..., cubes, 3])."""
    on_table = np.abs(states[..., 2] - TABLE_Z) <= rules.rest
    return on_table | stands_on(states, rules).any(axis=-1)


def held(move: np.ndarray) -> np.ndarray:
    """[B, T, cubes]: the cube that moved most recently (at or before each step) — the one the gripper
    may be holding."""
    b, t, n = move.shape
    last = np.full((b, t), -1)
    current = np.full(b, -1)
    for k in range(t):
        any_move = move[:, k].any(axis=1)
        current = np.where(any_move, move[:, k].argmax(axis=1), current)
        last[:, k] = current
    return last[..., None] == np.arange(n)


def sustained(flags: np.ndarray, steps: int) -> np.ndarray:
    """[B, T, ...]: whether `flags` holds for `steps` steps in a row from each step on."""
    t = flags.shape[1]
    if steps > t:
        return np.zeros_like(flags)
    runs = np.cumsum(np.concatenate([np.zeros_like(flags[:, :1], dtype=int), flags.astype(int)], axis=1), axis=1)
    out = np.zeros_like(flags)
    out[:, : t - steps + 1] = (runs[:, steps:] - runs[:, : t - steps + 1]) == steps
    return out


def implausible(plans: np.ndarray, rules: CubeRules = CubeRules(),
                effector: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Each test's verdict per plan step ([B, T] booleans): several_moving, mid_air, collision,
    obstructed, and untouched when `effector` [B, T, 3] is given (marked where the stretch starts)."""
    plans = np.asarray(plans, dtype=np.float64)
    move = moving(plans, rules)                                                       # [B, T, n]
    n = plans.shape[2]
    dist = np.linalg.norm(plans[:, :, :, None] - plans[:, :, None, :], axis=-1)      # [B, T, n, n]
    dist = np.where(np.eye(n, dtype=bool), np.inf, dist)
    started = move & ~np.concatenate([np.zeros_like(move[:, :1]), move[:, :-1]], axis=1)
    verdicts = {
        "several_moving": moving(plans, rules, rules.several).sum(axis=-1) > 1,
        "mid_air": (~move & ~held(move) & ~supported(plans, rules)).any(axis=-1),
        "collision": (dist < rules.overlap).any(axis=(-1, -2)),
        "obstructed": (started & stands_on(plans, rules).any(axis=-2)).any(axis=-1),
    }
    if effector is not None:
        away = np.linalg.norm(plans - np.asarray(effector, dtype=np.float64)[:, :, None], axis=-1) > rules.reach
        verdicts["untouched"] = sustained(move & fast(plans, rules) & away, rules.window).any(axis=-1)
    return verdicts


def score_cube_plans(plans: np.ndarray, cube: int, goal_xyz, *, tolerance: float = GOAL_TOLERANCE,
                     horizon: int | None = None, rules: CubeRules = CubeRules()) -> PlanScores:
    """Scores of plans [B, T, cubes, 3] (start first) that move cube `cube` toward `goal_xyz` [3]. A plan
    is judged up to and including its arrival (where it would be cut); distances are the target cube's
    straight-line distance to its goal."""
    plans = np.asarray(plans, dtype=np.float64)
    b, t = plans.shape[:2]
    horizon = t - 1 if horizon is None else horizon
    dist = np.linalg.norm(plans[:, :, cube] - np.asarray(goal_xyz, dtype=np.float64), axis=-1)     # [B, T]
    reached = dist <= tolerance
    arrival = np.where(reached.any(axis=1), reached.argmax(axis=1), -1)
    upto = np.where(arrival >= 0, arrival, t - 1)
    bad = np.zeros((b, t), dtype=bool)
    for verdict in implausible(plans, rules).values():
        bad |= verdict
    valid = ~(bad & (np.arange(t)[None] <= upto[:, None])).any(axis=1)
    reward = np.where(valid & (arrival >= 0), (horizon - arrival) / horizon, 0.0)
    return PlanScores(reward, valid, arrival, dist[:, -1], dist.min(axis=1))
