"""The cube reward zeroes each of the five implausible plans, rewards a plausible arriving one, and judges
the oracle's real play data plausible."""

import numpy as np
import pytest

from cmctd.cube.world import load_cube_world
from cmctd.cube.reward import CUBE_SIZE, TABLE_Z, implausible, score_cube_plans

T = 60


def still(*xy) -> np.ndarray:
    """A plan [T, cubes, 3] with cubes resting on the table at the given xy."""
    return np.repeat(np.array([[x, y, TABLE_Z] for x, y in xy])[None], T, axis=0)


def carry(plan: np.ndarray, cube: int, to_xyz, lift: float = 0.08) -> np.ndarray:
    """Cube `cube` lifted, carried and put down at `to_xyz` over steps 10..50 of the plan."""
    plan = plan.copy()
    start = plan[0, cube].copy()
    to = np.asarray(to_xyz, dtype=np.float64)
    for k in range(10, T):
        u = min(1.0, (k - 10) / 40)
        p = start + u * (to - start)
        p[2] += lift * np.sin(np.pi * u)
        plan[k, cube] = p
    return plan


GOAL = (0.5, 0.1, TABLE_Z)


def test_a_single_cube_carried_to_its_goal_is_rewarded():
    plan = carry(still((0.4, -0.1), (0.3, 0.2)), 0, GOAL)
    s = score_cube_plans(plan[None], 0, GOAL)
    assert s.valid[0] and s.arrival[0] > 40 and 0 < s.reward[0] < 1
    assert not any(v.any() for v in implausible(plan[None]).values())


def test_each_implausible_plan_gets_zero():
    base = still((0.4, -0.1), (0.3, 0.2), (0.5, -0.2))
    cases = {}
    both = carry(carry(base, 0, GOAL), 1, (0.3, 0.0, TABLE_Z))
    cases["several_moving"] = both
    hang = carry(base, 0, GOAL)
    hang[45:, 0] = (0.45, 0.05, 0.15)                    # stops 13 cm above the table, far from the others
    hang = carry(hang, 1, (0.3, 0.05, TABLE_Z))          # then another cube moves: the first is not held
    hang[:, 1] = np.where(np.arange(T)[:, None] < 50, base[:, 1], hang[:, 1])
    cases["mid_air"] = hang
    cases["collision"] = carry(base, 0, (0.3, 0.2 + 0.5 * CUBE_SIZE, TABLE_Z))   # into cube 1
    stacked = base.copy()
    stacked[:, 1] = (0.4, -0.1, TABLE_Z + CUBE_SIZE)    # cube 1 stands on cube 0
    cases["obstructed"] = carry(stacked, 0, GOAL)       # and cube 0 is pulled out from under it
    for name, plan in cases.items():
        verdicts = implausible(plan[None])
        assert verdicts[name].any(), name
        s = score_cube_plans(plan[None], 0, GOAL)
        assert not s.valid[0] and s.reward[0] == 0.0, name


def test_a_cube_moving_without_the_effector_is_untouched_and_implausible():
    plan = carry(still((0.4, -0.1), (0.3, 0.2)), 0, GOAL)
    holding = plan[:, 0] + (0.0, 0.0, 0.01)                 # the effector 1 cm above the cube it carries
    assert not implausible(plan[None], effector=holding[None])["untouched"].any()
    parked = np.repeat(np.array([[0.45, 0.3, 0.25]]), T, axis=0)     # the arm stays away while the cube travels
    verdicts = implausible(plan[None], effector=parked[None])
    assert verdicts["untouched"][0, 10:45].any() and not verdicts["untouched"][0, :5].any()
    late = holding.copy()
    late[10:18] = parked[10:18]                              # away for 8 steps only: below the 10-step window
    assert not implausible(plan[None], effector=late[None])["untouched"].any()
    assert "untouched" not in implausible(plan[None])             # no effector given: four tests


def test_a_held_cube_may_pause_in_the_air():
    plan = carry(still((0.4, -0.1), (0.3, 0.2)), 0, GOAL)
    plan[30:42, 0] = plan[30, 0]                         # held still 5+ cm up for 12 steps
    assert plan[30, 0, 2] > TABLE_Z + 0.03
    assert score_cube_plans(plan[None], 0, GOAL).valid[0]


def test_the_oracles_play_data_is_judged_plausible():
    from cmctd.cube import data as play_data

    world = load_cube_world("cube-double")
    d = play_data.play_episodes(world, seed=0, split="train", first=0, count=1)
    states = world.cube_positions(d["observations"])                # [1001, 2, 3]
    effector = world.plan_states(d["observations"])[:, :3]
    windows = np.stack([states[t: t + 100] for t in range(0, 900, 25)])
    verdicts = implausible(windows, effector=np.stack([effector[t: t + 100] for t in range(0, 900, 25)]))
    assert "untouched" in verdicts
    bad = np.zeros(len(windows), bool)
    for v in verdicts.values():
        bad |= v.any(axis=1)
    assert bad.mean() <= 0.1, {k: float(v.any(axis=1).mean()) for k, v in verdicts.items()}
