"""The ant controller: trained on hindsight xy subgoals, blind to its own xy, round-trips its file, is
judged in MuJoCo by an exact judge (the data's own actions reproduce the data over one window)."""

import numpy as np
import pytest

from cmctd.antmaze.controller import judge_controller
from cmctd.antmaze.episode import AntEpisode
from cmctd.antmaze.oracle import CellPathPlanner
from cmctd.errors import UserError
from cmctd.planning.goal_controller import load_controller, save_controller
from cmctd.pointmaze.world import task_query


def test_controller_ignores_where_the_ant_is(ant, tiny_controller):
    rng = np.random.default_rng(0)
    ob = rng.normal(size=(4, 29))
    moved = ob.copy()
    moved[:, :2] += 20.0
    goal = ob[:, :2] + 1.0
    assert np.allclose(tiny_controller.act(ob, goal), tiny_controller.act(moved, goal + 20.0))
    assert tiny_controller.act(ob, goal).shape == (4, 8)


def test_controller_file_round_trip_and_bad_files(ant, tiny_controller, tmp_path):
    path = tmp_path / "c.pt"
    digest = save_controller(tiny_controller, path)
    back = load_controller(path, ant)
    assert back.content_hash == digest
    ob = np.random.default_rng(1).normal(size=(3, 29))
    assert np.allclose(back.act(ob, ob[:, :2] + 1), tiny_controller.act(ob, ob[:, :2] + 1))
    from cmctd.antmaze.world import load_ant_world

    with pytest.raises(UserError, match="trained on 'antmaze-medium'"):
        load_controller(path, load_ant_world("antmaze-large"))
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(UserError):
        load_controller(path, ant)


def test_judge_is_exact_with_the_data_actions(ant, tiny_controller, navigate):
    _, val = navigate
    replay = judge_controller(ant, tiny_controller, val, 1001, starts=5, window=10, policy="replay")
    still = judge_controller(ant, tiny_controller, val, 1001, starts=5, window=10, policy="still")
    assert replay["success_pct"] == 100.0 and replay["error_median"] < 1e-3
    assert still["error_median"] > replay["error_median"]


def test_cell_path_oracle_runs_the_controller_to_the_step_limit(ant, tiny_controller):
    """A plan the ant does not finish is drawn again from where it stands until the episode's limit."""
    ep = AntEpisode(ant, task_query(ant.world, 1), tiny_controller, max_steps=60)
    solution = CellPathPlanner().solve(ep, np.random.default_rng(0))
    ep.close()
    assert ep.steps == 60 or ep.success or ep.flipped
    assert solution.stats["follows"] == len(ep.plans) >= 1 and len(ep.path) == ep.steps + 1


def test_a_plan_that_arrives_is_walked_on_to_the_goal(ant):
    """A plan ending within a search's arrival radius (1.0) of the goal goes on to the goal itself (the env
    succeeds within 0.5) and 10 steps through it the way it came; one that ends farther stops where it
    ends."""
    from cmctd.antmaze.episode import ARRIVAL, PACE, SUBGOAL_STEPS

    ep = AntEpisode(ant, task_query(ant.world, 1), _Recorder(), max_steps=10)
    goal = ep.target
    short = np.array([goal + [3.0, 0.0], goal + [0.8 * ARRIVAL, 0.0]])
    route = ep.track(short).plan
    assert np.allclose(route[0], short[0]) and np.linalg.norm(route - goal, axis=1).min() < PACE
    assert np.allclose(route[-1], goal - [SUBGOAL_STEPS * PACE, 0.0])
    far = np.array([goal + [3.0, 0.0], goal + [1.5 * ARRIVAL, 0.0]])
    assert np.allclose(ep.track(far).plan[-1], far[-1])
    ep.close()


class _Recorder:
    """A controller stand-in that records the subgoals it is handed and stands still."""

    def __init__(self):
        self.goals, self.togo = [], []

    def act(self, obs, goals, steps=None):
        self.goals.append(np.array(goals[0]))
        self.togo.append(steps)
        return np.zeros((len(obs), 8))


def test_tracking_hands_a_reachable_subgoal_ahead_of_progress(ant):
    """A plan's route is walked at PACE whatever its own pace; subgoals are 10 route points ahead of the
    nearest one (not of the clock), and never farther than REACH from the ant, along the same direction."""
    from cmctd.antmaze.episode import PACE, REACH, SUBGOAL_STEPS

    rec = _Recorder()
    ep = AntEpisode(ant, task_query(ant.world, 1), rec, max_steps=10)
    start = ep.xy
    near = start + np.linspace(0, 1, 40)[:, None] * np.array([4.0, 0.0])          # 40 points along +x, 4 m
    ep.follow(near, max_steps=3)
    assert np.allclose(rec.goals[0], start + [SUBGOAL_STEPS * PACE, 0.0]) and rec.togo[0] == SUBGOAL_STEPS
    far = start + np.array([10.0, 0.0]) + np.linspace(0, 1, 40)[:, None] * np.array([1.0, 0.0])
    rec.goals.clear()
    before = len(ep.path) - 1
    ep.follow(far, max_steps=3)
    ep.close()
    offset = rec.goals[0] - ep.path[before]
    assert np.linalg.norm(offset) == pytest.approx(REACH) and offset[0] > 0 and abs(offset[1]) < 0.1 * REACH
