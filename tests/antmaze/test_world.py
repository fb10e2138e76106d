"""The ant worlds as OGBench simulates them, the gait's wiring, and the expert walking the maze."""

import numpy as np
import pytest

from cmctd.antmaze.episode import AntEpisode
from cmctd.antmaze.gait import ACTUATED, GAIT
from cmctd.antmaze.oracle import ExpertPlanner, reference_steps
from cmctd.antmaze.world import load_ant_world, torso_yaw
from cmctd.errors import UserError
from cmctd.pointmaze.world import task_query


def test_world_is_read_from_the_env(ant):
    maze = ant.world
    assert maze.geometry.grid.shape == (8, 8) and maze.geometry.unit == 4.0 and maze.goal_tolerance == 0.5
    assert [t.start_ij for t in maze.tasks] == [(1, 1), (6, 1), (5, 3), (6, 5), (2, 6)]
    env = ant.make_env()
    ob, _ = env.reset(seed=0)
    u = env.unwrapped
    assert ob.shape == (29,) and np.allclose(ob, np.concatenate([u.data.qpos, u.data.qvel]))
    assert ant.plan_states(ob).shape == (2,) and ant.controller_obs(ob).shape == (27,) == (ant.controller_obs_dim(),)
    env.close()
    with pytest.raises(UserError, match="unknown ant env"):
        load_ant_world("antmaze-teleport")


def test_gait_drives_the_joints_the_env_actuates(ant):
    """Actuator k of the env drives joint ACTUATED[k] of the observation's joint order."""
    env = ant.make_env()
    m = env.unwrapped.model
    joints = [m.joint(i).name for i in range(1, m.njnt)]
    assert [joints[k] for k in ACTUATED] == [m.joint(m.actuator_trnid[a, 0]).name for a in range(m.nu)]
    env.close()


def test_torso_yaw_of_a_turned_quaternion():
    ob = np.zeros(29)
    ob[3:7] = [np.cos(0.4), 0, 0, np.sin(0.4)]                 # 0.8 rad about z
    assert torso_yaw(ob) == pytest.approx(0.8)


def test_gait_walks_the_commanded_way(ant):
    """Open corridor of the medium maze, heading +x from cell (1,1): the ant moves along +x, not y."""
    ep = AntEpisode(ant, task_query(ant.world, 1), None)
    u = ep.env.unwrapped
    xy0 = ep.ob[:2].copy()
    for t in range(30):
        ob, *_ = ep.env.step(GAIT.action(ep.ob, 0.0, t))
        ep.record(ob)
    moved = ep.ob[:2] - xy0
    ep.close()
    assert moved[0] > 2.0 and abs(moved[1]) < 1.0 and not ep.flipped and u is not None


def test_expert_solves_a_task_and_is_the_step_reference(ant):
    query = task_query(ant.world, 3)
    ep = AntEpisode(ant, query, None, seed=0)
    ExpertPlanner().solve(ep, np.random.default_rng(0))
    ep.close()
    assert ep.success and not ep.flipped and 100 < ep.steps < 400
    assert reference_steps(ep) == ep.steps                                   # the same reset, the same walk
