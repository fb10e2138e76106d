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
