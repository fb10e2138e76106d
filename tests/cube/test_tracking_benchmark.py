"""The cube tracking benchmark's move-by-move solution (`benchmarks/cube_tracking.py`, evaluator side):
stacks are built bottom-up, a swap goes through a temporary spot clear of every goal and cube."""

import importlib.util
from pathlib import Path

import numpy as np

SPEC = importlib.util.spec_from_file_location(
    "cube_tracking", Path(__file__).resolve().parents[2] / "benchmarks" / "cube_tracking.py")
bench = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(bench)
BOUNDS = (np.array([0.3, -0.3]), np.array([0.55, 0.3]))


def test_a_stack_is_built_bottom_up():
    cubes = np.array([[0.35, 0.1, 0.02], [0.45, -0.1, 0.02]])
    goals = np.array([[0.5, 0.0, 0.06], [0.5, 0.0, 0.02]])       # cube 0 goes on top of cube 1
    cube, target = bench.next_move(cubes, goals, np.random.default_rng(0), BOUNDS)
    assert cube == 1 and np.allclose(target, goals[1])
    cubes[1] = goals[1]
    cube, target = bench.next_move(cubes, goals, np.random.default_rng(0), BOUNDS)
    assert cube == 0 and np.allclose(target, goals[0])
    cubes[0] = goals[0]
    assert bench.next_move(cubes, goals, np.random.default_rng(0), BOUNDS) is None


def test_a_swap_goes_through_a_free_temporary_spot():
    cubes = np.array([[0.35, 0.1, 0.02], [0.45, -0.1, 0.02]])
    goals = cubes[::-1].copy()                                     # each cube on the other's place
    cube, target = bench.next_move(cubes, goals, np.random.default_rng(0), BOUNDS)
    assert target[2] == 0.02
    assert (np.linalg.norm(goals[:, :2] - target[:2], axis=1) >= bench.CLEAR).all()
    assert (np.linalg.norm(cubes[:, :2] - target[:2], axis=1) >= bench.CLEAR).all()
    cubes[cube] = target                                           # then each cube can go to its goal
    other, to = bench.next_move(cubes, goals, np.random.default_rng(0), BOUNDS)
    assert other != cube and np.allclose(to, goals[other])


def test_a_stacked_cube_goes_onto_the_cube_really_under_its_goal():
    cubes = np.array([[0.35, 0.1, 0.02], [0.515, 0.0, 0.02]])     # cube 1 placed 1.5 cm off its goal
    goals = np.array([[0.5, 0.0, 0.06], [0.5, 0.0, 0.02]])
    cube, target = bench.next_move(cubes, goals, np.random.default_rng(0), BOUNDS)
    assert cube == 0 and np.allclose(target, [0.515, 0.0, 0.06])


def test_the_cube_moved_aside_is_the_one_in_the_way():
    # a three-cube stack (1 under 2 under 0) whose middle cube fell beside it onto the bottom's spot: only
    # cube 2 is in the way; cube 0 (unsolved, free, elsewhere) is not moved aside again and again
    goals = np.array([[0.425, 0.2, 0.10], [0.425, 0.2, 0.02], [0.425, 0.2, 0.06]])
    cubes = np.array([[0.5, 0.0, 0.02], [0.39, 0.17, 0.02], [0.43, 0.205, 0.02]])
    cube, target = bench.next_move(cubes, goals, np.random.default_rng(0), BOUNDS)
    assert cube == 2 and target[2] == 0.02
    assert (np.linalg.norm(goals[:, :2] - target[:2], axis=1) >= bench.CLEAR).all()


def test_the_replanned_oracle_plans_each_move_from_the_state_the_controller_left():
    """`MoveOracle.plan_from` puts the oracle's env in the tracking env's state (a cube the arm knocked
    aside is where the next move starts from), and its move then starts at that state."""
    from cmctd.cube.episode import CubeEpisode
    from cmctd.cube.world import load_cube_world
    from tests.cube.test_episode import _StillController

    world = load_cube_world("cube-double")
    episode = CubeEpisode(world, 2, _StillController(load_cube_world("cube-single")), seed=0)
    oracle = bench.MoveOracle(world, 2, 0, 0.0)
    try:
        u = episode.env.unwrapped
        qpos = u._data.qpos.copy()
        qpos[u._model.joint("object_joint_0").qposadr[0]] += 0.05          # cube 0 pushed 5 cm in x
        u.set_state(qpos, u._data.qvel.copy())
        episode.ob = u.compute_observation()
        oracle.plan_from(episode.env)
        assert np.allclose(oracle.ob, episode.ob)
        plan = oracle.move()
        assert np.allclose(plan[0], world.plan_states(episode.ob))
    finally:
        oracle.close()
        episode.close()
