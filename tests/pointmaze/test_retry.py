"""A PointMaze run whose execution ends short of the goal (the point pinned on a wall corner that a plan
cut) searches again from where the agent stopped, in the Online Composer and the graph composers; the
paper's agent executes its one plan, as the paper's does."""

import numpy as np
import pytest

from cmctd.planning.episode import TRIES_IN_PLACE
from cmctd.pointmaze.episode import MazeEpisode
from cmctd.pointmaze.world import task_query
from cmctd.planning.settings import PlannerSettings
from tests.pointmaze.test_knowledge import medium_setup, small_inprocess_options

CUT = 30


class CutFirstFollow(MazeEpisode):
    """An episode whose first plan is followed for `CUT` steps only: a run that ended short."""

    def follow(self, plan, max_steps=None, **kw):
        if not self.plans:
            max_steps = CUT if max_steps is None else min(max_steps, CUT)
        return super().follow(plan, max_steps=max_steps, **kw)


def run(planner, world, seed=0):
    episode = CutFirstFollow(world, task_query(world, 3), seed=seed)
    try:
        stats = planner.solve(episode, np.random.default_rng(seed)).stats
        return episode, stats
    finally:
        episode.close()


def test_an_online_run_that_ends_short_searches_again_from_where_it_stopped(medium):
    from cmctd.planning.registry import make_planner

    settings = PlannerSettings()
    episode, stats = run(make_planner("online", medium_setup(settings), settings), medium)
    assert episode.success and stats["searches"] == len(episode.plans) == 2
    assert np.allclose(episode.plans[1][0], episode.path[CUT], atol=1e-9)   # the second starts where it stood
    assert len(episode.path) - 1 == episode.steps > CUT


def test_the_papers_agent_executes_its_one_plan(medium):
    from cmctd.planning.registry import make_planner

    settings = PlannerSettings(knowledge="paper")
    setup = medium_setup(settings)
    assert not setup.defaults.retry and medium_setup(PlannerSettings()).defaults.retry
    episode, stats = run(make_planner("online", setup, settings), medium)
    assert stats["searches"] == len(episode.plans) == 1 and episode.steps == CUT and not episode.success


@pytest.mark.parametrize("name", ["preplan", "distributed"])
def test_a_graph_composer_run_that_ends_short_searches_again(medium, name):
    from cmctd.cluster.composers import make_composer

    settings = PlannerSettings(samples=10, max_concat=3)
    composer = make_composer(name, medium_setup(settings), settings, small_inprocess_options())
    try:
        episode, stats = run(composer, medium)
    finally:
        composer.close()
    assert episode.success and stats["searches"] == len(episode.plans) >= 2
    assert np.allclose(episode.plans[1][0], episode.path[CUT], atol=1e-9)


def scripted_outcome(job, reason: str, plan: np.ndarray, path: list[int]):
    """A graph search's outcome that says `reason` and hands back `plan` (a back end's `search` replaced)."""
    from cmctd.runtime.graph_search import SearchOutcome

    found = reason == "fits"
    return SearchOutcome(success=found, reason=reason, plan=plan, path=path, plan_steps=len(plan) - 1,
                         executed_steps=len(plan) - 1, edges=[], rounds=1, trees=len(job.trees),
                         dead_trees=0 if found else len(job.trees), expansions=0, samples=0, sampler_calls=0,
                         seconds=0.0)


@pytest.mark.parametrize("name", ["preplan", "distributed"])
def test_a_graph_composer_search_with_no_path_ends_the_run(medium, name):
    """A search that finds no path leaves the agent where it is: searching again from the same state
    would repeat it until the episode's steps run out (1 000 searches of a giant Preplan query with one
    neighbour did), so the run ends there."""
    from cmctd.cluster.composers import make_composer

    settings = PlannerSettings(samples=10, max_concat=3)
    composer = make_composer(name, medium_setup(settings), settings, small_inprocess_options())
    jobs = []

    def no_path(job):                      # the outcome of a search whose trees never joined the target
        jobs.append(job)
        return scripted_outcome(job, "no path", job.points[job.source][None], path=[])

    composer.backend.search = no_path
    try:
        episode, stats = run(composer, medium)
    finally:
        composer.close()
    assert len(jobs) == stats["searches"] == 1 and stats["reason"] == "no path" and not episode.success


def test_an_online_search_that_leaves_the_point_where_it_was_ends_the_run(medium, monkeypatch):
    """A search that finds no move hands the episode a plan of the current state alone: the point, at
    rest, stays put, and searching again asks the same question from the same state (a giant run with one
    fixed guidance scale made 724 such searches in its 1 000 steps), so the run ends after
    `TRIES_IN_PLACE` such searches in a row."""
    from cmctd.planning.registry import make_planner
    from cmctd.search.tree import SearchTree

    grown = []
    monkeypatch.setattr(SearchTree, "grow", lambda self, sampler, rng: grown.append(self))   # no child: no move
    settings = PlannerSettings()
    episode = MazeEpisode(medium, task_query(medium, 3), seed=0)
    try:
        stats = make_planner("online", medium_setup(settings), settings).solve(episode, np.random.default_rng(0)).stats
        assert len(grown) == stats["searches"] == TRIES_IN_PLACE == 2 and not stats["search_success"]
        assert 0 < episode.steps < episode.max_steps and not episode.success
        assert np.array_equal(episode.path[0], episode.path[-1])          # it did not move
    finally:
        episode.close()


def test_a_graph_composer_plan_that_pins_the_point_on_a_wall_ends_the_run(medium):
    """A stitched plan that hops through a wall (ε beyond the waypoints' spacing joins neighbours across
    walls) drives the point into a wall's corner, where it stays, jittering by 1e-7: the next search from
    there asks the same question (a giant run at ε = 5 searched 14 more times from one corner), so the run
    ends once `TRIES_IN_PLACE` follows in a row leave the point within `Episode.still` of where it was."""
    from cmctd.cluster.composers import make_composer

    settings = PlannerSettings(samples=10, max_concat=3)
    composer = make_composer("distributed", medium_setup(settings), settings, small_inprocess_options())
    jobs = []

    def through_the_wall(job):             # a "fitting" plan from where the agent is, into a wall's corner
        jobs.append(job)
        here, heading = job.points[job.source], np.array([1.0, 1.0 + 0.05 * len(jobs)])   # each a little apart
        plan = np.stack([here + 0.1 * k * heading for k in range(400)])
        return scripted_outcome(job, "fits", plan, path=[job.source, job.target])

    composer.backend.search = through_the_wall
    episode = MazeEpisode(medium, task_query(medium, 1), seed=0)
    try:
        stats = composer.solve(episode, np.random.default_rng(0)).stats
    finally:
        composer.close()
        episode.close()
    pinned = np.abs(episode.path[-1] - episode.plans[-1][0]).max()
    assert not episode.success and episode.steps < episode.max_steps
    assert len(jobs) == stats["searches"] == 1 + TRIES_IN_PLACE and 0 < pinned <= MazeEpisode.still
