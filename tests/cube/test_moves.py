"""The cube move-level search (`cmctd.cube.moves`): which moves a configuration offers, how a sampled
move is made trackable, how moves are scored, and the search on a tiny model end to end."""

import dataclasses

import numpy as np
import pytest

from cmctd.cube.knowledge import CubeKnowledge
from cmctd.cube.moves import (GRASP_CLOSE, MOVE_TOLERANCE, MoveObjective, MoveRequest, Workspace, movable, propose)
from cmctd.cube.world import load_cube_world
from cmctd.search.tree import SearchSpec

SPACE = Workspace((0.30, -0.25), (0.55, 0.25), 0.02)
DOUBLE = load_cube_world("cube-double")


def _objective(goal, world=DOUBLE, speed=0.025):
    knowledge = CubeKnowledge(world, speed, workspace=SPACE, plan_cache=True)
    spec = SearchSpec(target=tuple(np.ravel(goal)), guidance=(1.0, 2.0, 4.0), tolerance=0.04)
    return knowledge.objective(spec)


def test_the_knowledge_of_a_move_planner_searches_moves():
    assert isinstance(_objective([[0.4, 0, 0.02], [0.5, 0, 0.02]]), MoveObjective)
    assert not CubeKnowledge(DOUBLE, 0.025).moves


def test_a_swap_offers_only_temporary_spots_clear_of_every_goal_and_cube():
    cubes = np.array([[0.425, -0.1, 0.02], [0.425, 0.1, 0.02]])
    goal = cubes[::-1].copy()
    moves = propose(cubes, goal, 0.04, SPACE)
    assert moves and not any(m.to_goal for m in moves)        # each goal is taken by the other cube
    for m in moves:
        spot = np.array(m.target)
        for p in np.concatenate([goal, cubes[[1 - m.cube]]]):
            assert np.linalg.norm(spot[:2] - p[:2]) >= 0.08 - 1e-9


def test_a_stack_is_built_bottom_up_and_an_obstructed_cube_is_not_grasped():
    cubes = np.array([[0.425, -0.2, 0.02], [0.425, 0.2, 0.02]])
    goal = np.array([[0.425, 0.0, 0.02], [0.425, 0.0, 0.06]])
    to_goal = {m.cube for m in propose(cubes, goal, 0.04, SPACE) if m.to_goal}
    assert to_goal == {0}                                      # the top cube's goal has nothing under it yet
    placed = np.array([[0.425, 0.0, 0.02], [0.425, 0.2, 0.02]])
    assert {m.cube for m in propose(placed, goal, 0.04, SPACE) if m.to_goal} == {1}
    stacked = np.array([[0.425, 0.0, 0.02], [0.425, 0.0, 0.06]])
    assert movable(stacked).tolist() == [False, True]
    assert {m.cube for m in propose(stacked, np.array([[0.35, 0.1, 0.02], [0.5, 0.1, 0.02]]), 0.04, SPACE)} == {1}


def test_only_goal_moves_when_one_is_ready_else_the_cubes_in_the_way_make_room():
    goal = np.array([[0.425, 0.2, 0.02], [0.425, 0.2, 0.06], [0.425, 0.2, 0.10]])
    ready = np.array([[0.425, 0.2, 0.02], [0.35, -0.1, 0.02], [0.5, -0.2, 0.02]])
    moves = propose(ready, goal, 0.04, SPACE)
    assert [(m.cube, m.to_goal) for m in moves] == [(1, True)]  # cube 1 onto cube 0; cube 2 waits
    widened = propose(ready, goal, 0.04, SPACE, widen=True)     # the goal move was tried and found nothing
    assert widened[0] == moves[0] and len(widened) > 1 and not any(m.to_goal for m in widened[1:])
    objective = _objective(goal, world=load_cube_world("cube-triple"))
    state = np.r_[0.4, 0.0, 0.2, 0.0, ready.ravel()]
    targets = lambda r: {tuple(g) for g in r.goal}                           # noqa: E731
    assert targets(objective.request(state[None], 6)) == {tuple(goal[1])}    # first ask: the goal move only
    assert len(targets(objective.request(state[None], 6))) > 1              # asked again from there: widened
    # a botched stack: cube 2 sits on cube 0, where cube 1 must go; cube 1 is beside it on the table
    botched = np.array([[0.428, 0.198, 0.02], [0.451, 0.159, 0.02], [0.426, 0.199, 0.06]])
    moves = propose(botched, goal, 0.04, SPACE)
    assert moves and {m.cube for m in moves} == {2} and not any(m.to_goal for m in moves)


def _carry(start, end, steps=60, lift=0.1):
    """A sampled one-cube move [steps, 7]: the arm reaches the cube, the cube goes up, over and down."""
    plan = np.zeros((steps, 7))
    plan[:, 4:7] = start
    grab, put = 15, 45
    s = np.linspace(0, 1, put - grab)
    plan[grab:put, 4:7] = start + s[:, None] * (np.asarray(end) - start)
    plan[grab:put, 6] += lift * np.sin(np.pi * s)
    plan[put:, 4:7] = end
    plan[:, :3] = plan[:, 4:7]
    plan[:grab, :3] = np.asarray(start) + [0.0, -0.1, 0.1]
    plan[:, 3] = 0.55
    return plan


def _request(objective, state, cube, target, plans):
    base = objective.request(state[None], len(plans))
    fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
    fields.update(cube=np.full(len(plans), cube), goal=np.repeat(np.asarray(target, float)[None], len(plans), 0))
    return MoveRequest(**fields)


def test_a_sampled_move_becomes_a_trackable_world_plan():
    goal = np.array([[0.35, 0.1, 0.02], [0.5, 0.1, 0.02]])
    objective = _objective(goal)
    state = np.r_[0.4, 0.0, 0.2, 0.0, 0.35, -0.1, 0.02, 0.5, -0.1, 0.02]
    move = _carry(np.array([0.35, -0.07, 0.02]), np.array([0.35, 0.1, 0.02]))
    move[:15, 4:7] = np.array([0.35, -0.1, 0.02]) + np.linspace(0, 1, 15)[:, None] * [0.0, 0.03, 0.0]  # it creeps
    request = _request(objective, state, 0, goal[0], move[None])
    plan = objective.world_plans(move[None], request)[0]
    np.testing.assert_array_equal(plan[:, 7:10], np.repeat(state[None, 7:10], len(plan), 0))   # the other cube
    cube = plan[:, 4:7]
    lift = int(np.argmax(cube[:, 2] > 0.0205))
    np.testing.assert_allclose(cube[:lift], np.repeat(state[None, 4:7], lift, 0))             # no creep
    near = np.linalg.norm(plan[:lift, :3] - cube[:lift], axis=-1) <= 0.01
    assert near[-GRASP_CLOSE:].all() and plan[lift - GRASP_CLOSE, 3] < plan[lift - 1, 3]    # grasps in place
    scores = objective.score(plan[None], request)
    assert scores.valid[0] and scores.arrival[0] < 0                       # one cube of two is placed
    end = int(scores.end[0])
    assert np.linalg.norm(plan[end, 4:7] - goal[0]) <= MOVE_TOLERANCE
    assert plan[end, 3] == 0.0 and plan[end, 2] > plan[end, 6] + 0.04     # let go and risen clear
    assert objective.distance(plan[end]) == 1.0


def test_a_move_put_down_off_its_target_or_never_lifted_is_no_move():
    goal = np.array([[0.35, 0.1, 0.02], [0.5, 0.1, 0.02]])
    objective = _objective(goal)
    state = np.r_[0.4, 0.0, 0.2, 0.0, 0.35, -0.1, 0.02, 0.5, -0.1, 0.02]
    off = _carry(np.array([0.35, -0.1, 0.02]), np.array([0.35, 0.05, 0.02]))
    slide = _carry(np.array([0.35, -0.1, 0.02]), np.array([0.35, 0.1, 0.02]), lift=0.0)
    moves = np.stack([off, slide])
    request = _request(objective, state, 0, goal[0], moves)
    scores = objective.score(objective.world_plans(moves, request), request)
    assert not scores.valid.any()


def test_the_last_move_arrives():
    goal = np.array([[0.35, 0.1, 0.02], [0.5, 0.1, 0.02]])
    objective = _objective(goal)
    state = np.r_[0.4, 0.0, 0.2, 0.0, 0.35, -0.1, 0.02, 0.5, 0.1, 0.02]
    move = _carry(np.array([0.35, -0.1, 0.02]), np.array([0.35, 0.1, 0.02]))
    request = _request(objective, state, 0, goal[0], move[None])
    scores = objective.score(objective.world_plans(move[None], request), request)
    assert scores.valid[0] and scores.arrival[0] == scores.end[0] and scores.reward[0] > 0


def test_active_cubes_name_the_cube_the_arm_works_on():
    plan = np.zeros((6, 10))
    plan[:, 7:10] = [0.5, 0.0, 0.02]
    plan[3:, 4:7] = [0.1, 0.0, 0.0]            # cube 0 moves between frames 2 and 3
    assert DOUBLE.active_cubes(plan).tolist() == [0, 0, 0, 0, 0, 0]
    plan[5, 7:10] = [0.6, 0.0, 0.02]          # then cube 1
    assert DOUBLE.active_cubes(plan).tolist() == [0, 0, 0, 1, 1, 1]
    plan[5, 7:10] = [0.5, 0.0, 0.02]
    plan[1:, 7:10] = [0.503, 0.0, 0.02]       # cube 1 jostled by 3 mm first (the cube under a lifted one)
    assert DOUBLE.active_cubes(plan).tolist() == [0, 0, 0, 0, 0, 0]
    down = np.zeros((6, 10))                  # cube 0's last 3 cm down, 1 cm a frame, then cube 1 moves
    down[:, 4:7] = [0.4, 0.0, 0.02]
    down[:4, 6] = [0.05, 0.04, 0.03, 0.02]
    down[:, 7:10] = [0.5, 0.0, 0.02]
    down[5, 7:10] = [0.6, 0.0, 0.02]
    assert DOUBLE.active_cubes(down).tolist() == [0, 0, 0, 1, 1, 1]      # still in the gripper till it rests


class _Poison:
    """Stands in for what only the evaluator and the data generator may read: any use raises."""

    def __getattr__(self, name):
        raise AssertionError(f"a cube planner read the env's privileged state ({name})")

    def __getitem__(self, key):
        raise AssertionError(f"a cube planner read the env's privileged state ([{key!r}])")


def _poison(episode):
    """`episode` with the env's task record and the privileged fields of every step's info poisoned."""
    env = episode.env.unwrapped
    env.task_infos = _Poison()
    step = episode.env.step

    def poisoned_step(action):
        ob, reward, terminated, truncated, info = step(action)
        return ob, reward, terminated, truncated, {k: (_Poison() if k.startswith("privileged") else v)
                                                   for k, v in info.items()}

    episode.env.step = poisoned_step
    return episode


@pytest.mark.parametrize("world_name", ["cube-double"])
def test_the_move_search_runs_a_task_end_to_end_on_a_tiny_model(single, world_name):
    """One Online Composer run over the move objective on a tiny one-cube model trained on cube-single
    data, executed cube-wise by a tiny one-cube controller in a two-cube MuJoCo env; given an env whose
    privileged state is poisoned it plans exactly as before (the planner reads observations, the goal
    observation and what it learned from the data)."""
    from tests.cube.test_controller import _episodes
    from cmctd.planning.goal_controller import ControllerTraining, train_controller
    from cmctd.cube.family import FAMILY
    from cmctd.cube.knowledge import CUBE_GUIDANCE, data_speed
    from cmctd.diffusion.model_server import ModelServer
    from cmctd.diffusion.network import NetConfig
    from cmctd.diffusion.training import TrainConfig, train
    from cmctd.planning.evaluation import run_item
    from cmctd.planning.family import PlannerDefaults, Setup
    from cmctd.planning.online import OnlineComposer

    one, data = single
    eps, acts = _episodes(data, "observations"), _episodes(data, "actions")
    states = one.plan_states(eps)
    model = train(states[:1], states[1:], "cube-moves",
                  net_config=NetConfig(state_dim=7, grid_dim=0, fourier_period=1.0, plan_tokens=5, layers=1,
                                       d_model=32, ffn=64),
                  train_config=TrainConfig(steps=2, batch=8, val_every=2, val_batch=16, threads=1))
    model.info.update(speed=data_speed(states, one), workspace=SPACE.to_dict())
    world = load_cube_world(world_name)
    knowledge = CubeKnowledge.from_model(world, model)
    assert knowledge.moves
    controller = train_controller(one, eps[:1], acts[:1], eps[1:], acts[1:],
                                  training=ControllerTraining(steps=5, batch=32, threads=1))
    spec = SearchSpec(target=(0.0,) * 6, guidance=CUBE_GUIDANCE, tolerance=0.04, budget=2, samples=6,
                      sim_samples=3, max_concat=2, full_horizon=100)
    setup = Setup(FAMILY, world.name, world, model, knowledge, PlannerDefaults(guidance=CUBE_GUIDANCE),
                  extras={"controller": controller})
    online = OnlineComposer(ModelServer(model), spec, knowledge, retry=True)
    run = run_item(setup, 2, online, seed=0, max_steps=60)
    assert run.result.stats["expansions"] >= 1 and 0 < run.result.steps <= 60
    assert np.asarray(run.episode.states).shape[1] == world.state_dim
    episode = _poison(FAMILY.episode(setup, 2, 0, max_steps=60, noisy=False))
    try:
        online.solve(episode, np.random.default_rng(0))
    finally:
        episode.close()
    assert len(episode.plans) == len(run.episode.plans)
    for a, b in zip(episode.plans, run.episode.plans):
        np.testing.assert_array_equal(a, b)


def test_a_cube_goes_on_top_of_the_cube_below_its_goal_even_if_that_one_is_a_little_off():
    goal = np.array([[0.425, 0.0, 0.02], [0.425, 0.0, 0.06]])
    cubes = np.array([[0.45, 0.0, 0.02], [0.425, 0.2, 0.02]])         # cube 0 placed 2.5 cm off its goal
    move, = [m for m in propose(cubes, goal, 0.04, SPACE) if m.to_goal]
    assert move.cube == 1 and np.allclose(move.target, [0.45, 0.0, 0.06])


def test_one_move_windows_hold_the_approach_and_the_lift():
    from cmctd.cube.moves import WINDOW_LEAD, move_windows

    states = np.zeros((2, 400, 7))
    states[..., 6] = 0.02
    states[0, 150:200, 6] = 0.15                      # episode 0: one lift at step 150; episode 1: none
    windows = move_windows(states, 200)
    assert windows.shape == (1, 200 + WINDOW_LEAD[1] - WINDOW_LEAD[0], 7)
    assert int(np.argmax(windows[0, :, 6] > 0.03)) == WINDOW_LEAD[1]
    states[1, 30:60, 6] = 0.15                        # a lift 30 steps after the reset: from the reset on
    windows = move_windows(states, 200)
    assert len(windows) == 2 and int(np.argmax(windows[1, :, 6] > 0.03)) == 30


def test_a_carry_holds_its_cube_and_lands_on_its_target():
    """The effector carries the cube (a sampled one strays); a placement 1.5 cm off its target is drawn
    onto it."""
    goal = np.array([[0.45, 0.1, 0.06], [0.45, 0.1, 0.02]])
    objective = _objective(goal)
    state = np.r_[0.35, -0.1, 0.2, 0.0, 0.35, -0.1, 0.02, 0.45, 0.1, 0.02]
    move = _carry(np.array([0.35, -0.1, 0.02]), np.array([0.465, 0.1, 0.06]), lift=0.0)   # straight, low
    move[20:40, 0] += 0.03                                                                  # the arm strays
    request = _request(objective, state, 0, goal[0], move[None])
    plan = objective.world_plans(move[None], request)[0]
    cube = plan[:, 4:7]
    lift = int(np.argmax(cube[:, 2] > 0.021))
    placed = int(np.argmax((np.linalg.norm(cube - goal[0], axis=-1) < 1e-9)))
    assert placed > lift and np.allclose(cube[placed], goal[0])
    assert np.allclose(plan[lift:placed + 1, :3], cube[lift:placed + 1])                   # held


def test_a_cached_move_is_keyed_by_its_cube_and_made_again_from_wherever_the_arm_and_other_cubes_are():
    """The move search's plan cache (the paper's object-wise one): a move stored from one configuration
    is recalled for the same cube, start and target from another (the other cube moved, the arm
    elsewhere), rebuilt from there and valid there; a cube standing elsewhere finds nothing."""
    goal = np.array([[0.35, 0.1, 0.02], [0.5, 0.1, 0.02]])
    objective = _objective(goal)
    state = np.r_[0.4, 0.0, 0.2, 0.0, 0.35, -0.1, 0.02, 0.5, -0.1, 0.02]
    move = _carry(np.array([0.35, -0.1, 0.02]), np.array([0.35, 0.1, 0.02]))
    request = _request(objective, state, 0, goal[0], move[None])
    plans = objective.world_plans(move[None], request)
    scores = objective.score(plans, request)
    objective.remember(plans, request, scores)
    assert objective.cache.stored == 1
    elsewhere = np.r_[0.45, 0.15, 0.15, 0.0, 0.35, -0.1, 0.02, 0.5, 0.1, 0.02]   # cube 1 at its goal, arm moved
    found = objective.recall(objective.request(elsewhere[None], 3))
    assert found is not None and found.rest is None and objective.cache.hits == 1
    recalled = found.plans[0]
    np.testing.assert_array_equal(recalled[0], elsewhere)
    np.testing.assert_array_equal(recalled[:, 7:10], np.repeat(elsewhere[None, 7:10], len(recalled), 0))
    again = objective.score(recalled[None], request)
    assert again.valid[0] and again.arrival[0] >= 0                      # the last move, from there
    assert np.linalg.norm(recalled[again.end[0], 4:7] - goal[0]) <= MOVE_TOLERANCE
    moved = elsewhere.copy()
    moved[4:7] = [0.40, -0.1, 0.02]                                       # cube 0 is 5 cm away: another move
    assert objective.recall(objective.request(moved[None], 3)) is None


def test_each_search_has_a_plan_cache_of_its_own():
    """The next search of an episode starts after a move that may have failed in execution, its cube still
    at the stored move's start: it recalls nothing the search before stored; with the cache off, nothing."""
    goal = np.array([[0.35, 0.1, 0.02], [0.5, 0.1, 0.02]])
    knowledge = CubeKnowledge(DOUBLE, 0.025, workspace=SPACE, plan_cache=True)
    spec = SearchSpec(target=tuple(np.ravel(goal)), guidance=(1.0,), tolerance=0.04)
    first = knowledge.objective(spec)
    state = np.r_[0.4, 0.0, 0.2, 0.0, 0.35, -0.1, 0.02, 0.5, -0.1, 0.02]
    move = _carry(np.array([0.35, -0.1, 0.02]), np.array([0.35, 0.1, 0.02]))
    request = _request(first, state, 0, goal[0], move[None])
    plans = first.world_plans(move[None], request)
    first.remember(plans, request, first.score(plans, request))
    assert first.stats() == {"cache_hits": 0, "cache_stored": 1}
    assert first.recall(request) is not None and first.stats()["cache_hits"] == 1
    assert knowledge.objective(spec).recall(request) is None
    off = CubeKnowledge(DOUBLE, 0.025, workspace=SPACE, plan_cache=False)
    assert off.objective(spec).recall(request) is None


class StillSampler:
    """Every row a plan that stands still at its start (move-planner states); keeps the requests."""

    frame_stack = 1
    horizon = 59

    def __init__(self):
        self.requests = []

    def sample_many(self, calls):
        self.requests += [c.request for c in calls]
        return [np.repeat(c.request.starts[:, None], self.horizon + 1, axis=1) for c in calls]


def test_a_call_denoises_only_the_rows_the_plan_cache_did_not_answer():
    """With cube 0's move to its goal stored, an expansion sends the denoiser only the rows of the other
    moves, and chooses among all rows: the recalled move (the only one that arrives)."""
    from cmctd.search.tree import SearchTree

    goal = np.array([[0.35, 0.1, 0.02], [0.5, 0.1, 0.02]])
    knowledge = CubeKnowledge(DOUBLE, 0.025, workspace=SPACE, plan_cache=True)
    spec = SearchSpec(target=tuple(np.ravel(goal)), guidance=(1.0, 2.0), tolerance=0.04, samples=8,
                      children=1, budget=1, fast_replanning=False, full_horizon=400)
    state = np.r_[0.4, 0.0, 0.2, 0.0, 0.35, -0.1, 0.02, 0.5, 0.1 - 0.2, 0.02]
    tree = SearchTree(knowledge, state, spec)
    move = _carry(np.array([0.35, -0.1, 0.02]), np.array([0.35, 0.1, 0.02]))
    request = _request(tree.objective, state, 0, goal[0], move[None])
    plans = tree.objective.world_plans(move[None], request)
    tree.objective.remember(plans, request, tree.objective.score(plans, request))
    sampler = StillSampler()
    tree.expand(0, sampler, np.random.default_rng(0))
    (sent,) = sampler.requests             # (asked twice from the root: temporary spots for cube 0 too)
    stored = [int(c) == 0 and np.allclose(g, goal[0]) for c, g in zip(sent.cube, sent.goal)]
    assert not any(stored) and 1 in sent.cube
    assert len(sent) == spec.samples - spec.samples // 4              # 4 moves x 2 scales over 8 rows
    assert tree.objective.stats()["cache_hits"] == 1
    child = tree.nodes[1].segment
    assert np.linalg.norm(child[-1, 4:7] - goal[0]) <= MOVE_TOLERANCE        # the recalled move was chosen
