"""The Online Composer's closed loop on cube worlds: a run that stops short of the goal (the controller
lost the cube) searches again from where it stopped, with the executed tail as the root's history."""

import numpy as np

from cmctd.cube.knowledge import CUBE_GUIDANCE
from cmctd.planning.episode import FollowResult
from cmctd.planning.online import OnlineComposer
from cmctd.search.tree import SearchSpec, SearchTree


class RestOfMoveSampler:
    """Every candidate is what is left of the real move from its frame nearest the request's start (held
    at its end), shifted onto that start: a model that knows the move."""

    frame_stack = 10

    def __init__(self, move):
        self.move = move
        self.horizon = len(move) - 1

    def _plan(self, start):
        j = int(np.argmin(np.linalg.norm(self.move - start, axis=-1)))
        rest = np.concatenate([self.move[j:], np.repeat(self.move[-1:], j, axis=0)])
        return start + (rest - rest[0])

    def sample_many(self, calls):
        return [np.stack([self._plan(s) for s in c.request.starts]) for c in calls]


class StoppingEpisode:
    """An episode whose agent follows only the first `keep` steps of each plan; success: the cube within
    4 cm of its goal."""

    def __init__(self, start, goal, max_steps: int, keep: int = 20):
        self.start_state, self.target = start, goal
        self.states = [start]
        self.followed: list[np.ndarray] = []
        self.max_steps, self.keep, self.steps, self.success = max_steps, keep, 0, False

    @property
    def done(self) -> bool:
        return self.success or self.steps >= self.max_steps

    @property
    def steps_left(self) -> int:
        return self.max_steps - self.steps

    def follow(self, plan, max_steps=None):
        self.followed.append(plan)
        k = min(self.keep, len(plan) - 1, self.max_steps - self.steps)
        self.states += list(plan[1:1 + k])
        self.steps += k
        self.success = bool(np.linalg.norm(self.states[-1][4:7] - self.target) <= 0.04)
        return FollowResult(k, self.success)


def test_the_online_composer_searches_again_from_where_a_run_stopped(move):
    world, knowledge, real = move
    goal = real[-1, world.cube_dims(0)]
    spec = SearchSpec(target=tuple(goal), guidance=CUBE_GUIDANCE, tolerance=0.04, budget=2, samples=6,
                      sim_samples=3, max_concat=3, full_horizon=150)
    runs = {}
    for retry in (False, True):
        episode = StoppingEpisode(real[0], goal, max_steps=60)
        composer = OnlineComposer(RestOfMoveSampler(real), spec, knowledge, shortcut=False, retry=retry)
        runs[retry] = (episode, composer.solve(episode, np.random.default_rng(0)).stats)
    once, stats = runs[False]
    assert stats["searches"] == 1 and once.steps == 20 and not once.success
    again, stats = runs[True]
    assert again.success and stats["searches"] == len(again.followed) >= 2 and again.steps < 60
    stood = np.cumsum([0] + [min(20, len(p) - 1) for p in again.followed])
    for k, plan in enumerate(again.followed):             # each plan starts where the agent stood
        assert np.array_equal(plan[0], again.states[stood[k]])
    assert np.allclose(again.followed[1][:5], real[20:25])   # the second goes on with the rest of the move


def test_a_bounded_tree_plans_no_further_than_the_steps_it_has(move):
    """Cube plans execute as planned: a plan arriving after `full_horizon` steps is no goal and no node
    past them is expanded; unbounded (PointMaze), the same plan is the goal."""
    world, knowledge, real = move
    goal = real[-1, world.cube_dims(0)]
    arrival = int(np.argmax(np.linalg.norm(real[:, world.cube_dims(0)] - goal, axis=-1) <= 0.04))
    assert arrival > 20
    trees = {}
    for bounded in (False, True):
        spec = SearchSpec(target=tuple(goal), guidance=CUBE_GUIDANCE, tolerance=0.04, budget=6, samples=3,
                          sim_samples=3, max_concat=3, full_horizon=arrival - 5, fast_replanning=False)
        trees[bounded] = SearchTree(knowledge, real[0], spec)
        trees[bounded].objective.bounded = bounded    # the cube objective's (True), or PointMaze's (False)
        trees[bounded].grow(RestOfMoveSampler(real), np.random.default_rng(0))
    assert trees[False].result().success and trees[False].expansions == 2   # one round: the root's two slots
    bounded = trees[True]
    assert not bounded.result().success and bounded.result().reason == "no progress"
    assert all(bounded.steps_of(i) >= arrival for i in range(1, len(bounded.nodes)))   # children: not expanded
    assert bounded.expansions == 2                         # the root's two child slots, nothing under them
