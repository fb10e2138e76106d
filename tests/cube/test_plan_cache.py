"""The cube search's plan cache: successful one-cube moves are stored, found again only for the same cube
from (nearly) the same start toward (nearly) the same goal, shifted onto the new start with the other
cubes held, and a search tree takes a stored move instead of a denoising call."""

from dataclasses import replace

import numpy as np

from cmctd.cube.world import load_cube_world
from cmctd.cube.knowledge import CUBE_GUIDANCE, CubeKnowledge
from cmctd.cube.plan_cache import PLAN_CACHE_EPSILON, PlanCache
from cmctd.search.tree import SearchSpec, SearchTree


class ReplaySampler:
    """Every candidate of every call is the same plan; counts the calls it was asked."""

    frame_stack = 10

    def __init__(self, plan):
        self.plan = plan
        self.horizon = len(plan) - 1
        self.calls = 0

    def sample_many(self, calls):
        self.calls += len(calls)
        return [np.repeat(self.plan[None], len(c.request), axis=0) for c in calls]


def _spec(goal) -> SearchSpec:
    return SearchSpec(target=tuple(goal), guidance=CUBE_GUIDANCE, tolerance=0.04, budget=2, samples=6,
                      sim_samples=3, max_concat=3, full_horizon=150)


def _cached(knowledge: CubeKnowledge, cache: bool) -> CubeKnowledge:
    """`knowledge` with the plan cache on or off (the `--no-plan-cache` ablation)."""
    return replace(knowledge, plan_cache=cache)


def _asked(objective, history, n: int = 2):
    """`history` and the request a tree would make from it."""
    return history, objective.request(history, n)


def _recall(objective, history):
    """The one plan recalled for every row of a request from `history`."""
    found = objective.recall(_asked(objective, history)[1])
    assert found is not None and found.answered.all() and found.rest is None
    assert all(np.array_equal(plan, found.plans[0]) for plan in found.plans)
    return found.plans[0]


def test_a_stored_move_is_found_only_for_the_same_cube_start_and_goal():
    cache = PlanCache()
    plan = np.cumsum(np.full((5, 7), 0.01), axis=0)
    goal = np.array([0.5, 0.1, 0.02])
    cache.add(0, plan, goal)
    cache.add(0, plan + 1e-4, goal)                       # an equivalent move is not stored twice
    assert cache.stored == 1
    assert cache.find(0, plan[0], goal) is not None
    assert cache.find(0, plan[0] + 0.9 * PLAN_CACHE_EPSILON / np.sqrt(7), goal) is not None
    assert cache.find(0, plan[0] + 2 * PLAN_CACHE_EPSILON, goal) is None
    assert cache.find(0, plan[0], goal + 2 * PLAN_CACHE_EPSILON) is None
    assert cache.find(1, plan[0], goal) is None


def test_the_objective_stores_successful_moves_and_recalls_them_shifted(move):
    world, knowledge, real = move
    goal = real[-1, world.cube_dims(0)]
    objective = _cached(knowledge, True).objective(_spec(goal))
    request = objective.request(real[:1], 1)
    still = np.repeat(real[:1], len(real), axis=0)                  # valid, but the cube never arrives
    objective.remember(still[None], request, objective.score(still[None], request))
    assert objective.cache.stored == 0 and objective.recall(request) is None
    objective.remember(real[None], request, objective.score(real[None], request))
    assert objective.cache.stored == 1
    found = objective.recall(request)
    assert found.answered.all() and found.rest is None and np.array_equal(found.plans[0], real)
    nearby = real[0] + np.r_[0.004, 0, 0, 0, 0, 0, 0]                  # the effector 4 mm off
    shifted = _recall(objective, nearby[None])
    assert np.allclose(shifted, real + (nearby - real[0]))
    assert objective.recall(_asked(objective, (real[0] + np.r_[0.05, 0, 0, 0, 0, 0, 0])[None])[1]) is None
    assert objective.stats() == {"cache_hits": 2, "cache_stored": 1}
    assert _cached(knowledge, False).objective(_spec(goal)).recall(request) is None


def test_the_other_cubes_are_held_where_they_are():
    world = load_cube_world("cube-double")
    knowledge = CubeKnowledge(world, 0.03, plan_cache=True)
    start = np.r_[0.4, 0.0, 0.2, 0.5, 0.40, 0.10, 0.02, 0.40, -0.10, 0.02]
    plan = np.repeat(start[None], 21, axis=0)
    plan[:, 4:7] += np.linspace(0, 1, 21)[:, None] * np.r_[0.10, 0.0, 0.0]      # cube 0 carried 10 cm,
    plan[:, 6] += 0.05 * np.sin(np.pi * np.linspace(0, 1, 21))                    # lifted on its way
    plan[:, 7:10] += np.linspace(0, 1, 21)[:, None] * np.r_[0.0, 0.002, 0.0]    # cube 1 nudged 2 mm
    plan[:, :3] = plan[:, 4:7] + np.r_[0.0, 0.0, 0.01]                           # in the gripper
    start = plan[0]
    objective = _cached(knowledge, True).objective(_spec(np.r_[plan[-1, 4:7], 0.6, -0.1, 0.02]))
    request = objective.request(start[None], 2)
    rows = np.repeat(plan[None], 2, axis=0)
    objective.remember(rows, request, objective.score(rows, request))
    assert objective.cache.stored == 1
    recalled = _recall(objective, start[None])
    assert np.array_equal(recalled[:, 4:7], plan[:, 4:7])
    assert np.array_equal(recalled[:, 7:10], np.repeat(start[None, 7:10], 21, axis=0))


def test_a_search_takes_a_stored_move_instead_of_a_denoising_call(move):
    world, knowledge, real = move
    goal = real[-1, world.cube_dims(0)]
    counts = {}
    for cache in (False, True):
        sampler = ReplaySampler(np.repeat(real[:1], len(real), axis=0))   # sampled candidates never arrive
        tree = SearchTree(_cached(knowledge, cache), real[0], _spec(goal))
        if cache:
            request = tree.objective.request(real[:1], 1)
            tree.objective.remember(real[None], request, tree.objective.score(real[None], request))
        tree.expand(0, sampler, np.random.default_rng(0))
        counts[cache] = sampler.calls
        if cache:
            assert tree.goal_node is not None
            found = tree.plan(tree.goal_node)              # the stored move, up to the cube's arrival
            assert 1 < len(found) <= len(real) and np.array_equal(found, real[:len(found)])
            assert tree.objective.stats()["cache_hits"] == 1
        else:
            assert tree.goal_node is None
    assert counts == {False: 2, True: 1}            # two child slots; the cache answers one of them
