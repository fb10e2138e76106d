"""The ant's diffusion planners (the shipped medium planner, knowledge, waypoints and graph, tiny search
limits): data only (the same plans with a poisoned map), the same plans on Ray as in process, and plans
the controller executes from the reset."""

import numpy as np
import pytest

from tests.pointmaze.test_knowledge import poisoned

from cmctd.antmaze.episode import PACE, AntEpisode
from cmctd.antmaze.family import FAMILY
from cmctd.antmaze.world import AntWorld, load_ant_world
from cmctd.cluster.composers import RuntimeOptions, make_composer
from cmctd.planning.settings import PlannerSettings
from cmctd.pointmaze.world import task_query
from cmctd.runtime.graph_search import SearchSettings

NAME = "antmaze-medium"
SETTINGS = PlannerSettings(budget=3, max_concat=2, samples=6)
FEW = SearchSettings(iterations=2, per_call=1)
STEPS = 40


def ant_plans(name: str, query, backend: str = "inprocess"):
    """The plans `name` hands the controller in the first `STEPS` steps of `query`, seed 0, and the
    episode's executed path."""
    setup = FAMILY.load(NAME, SETTINGS, {})
    planner = make_composer(name, setup, SETTINGS, RuntimeOptions(backend=backend, dc=FEW, query=FEW, neighbours=2))
    episode = AntEpisode(setup.world, query, setup.extras["controller"], max_steps=STEPS, seed=0)
    try:
        planner.solve(episode, np.random.default_rng(0))
    finally:
        episode.close()
        planner.close()
    return episode.plans, np.asarray(episode.path)


@pytest.fixture(scope="module")
def query():
    return task_query(load_ant_world(NAME).world, 1)


@pytest.mark.parametrize("name", ["online", "replan", "distributed", "preplan"])
def test_an_ant_planner_never_reads_the_map(query, monkeypatch, name):
    """The same seed plans the same when the maze's map is poisoned (any read of it fails the test)."""
    before, path = ant_plans(name, query)
    blind = poisoned(load_ant_world(NAME).world)
    monkeypatch.setattr(AntWorld, "world", property(lambda self: blind))
    after, _ = ant_plans(name, query)
    assert len(before) == len(after) > 0 and all(np.array_equal(a, b) for a, b in zip(before, after))
    # the plans are the ant's xy from where it stands, and the controller walks the ant along them
    assert before[0].shape[1] == 2 and np.linalg.norm(before[0][0] - path[0]) < 0.3
    assert len(path) == STEPS + 1 and np.linalg.norm(path[-1] - path[0]) > 1.0


def test_ant_plans_are_the_same_on_ray_and_in_process(query):
    pytest.importorskip("ray")
    import ray

    local, _ = ant_plans("distributed", query)
    ray.init(address="local", num_cpus=2, include_dashboard=False, object_store_memory=100 * 2**20,
             log_to_driver=False, logging_level="ERROR")
    try:
        remote, _ = ant_plans("distributed", query, backend="ray")
    finally:
        ray.shutdown()
    assert len(local) == len(remote) > 0 and all(np.array_equal(a, b) for a, b in zip(local, remote))


def test_the_ant_composers_count_plans_in_the_ants_steps(query):
    """A shortcut plan runs at the speed limit, the ant walks its route at `PACE`: the length limit the
    graph composers check counts the ant's steps, more than the plan's own."""
    plans, _ = ant_plans("online", query)
    knowledge = FAMILY.load(NAME, SETTINGS, {}).knowledge
    plan = plans[0]
    length = float(np.linalg.norm(np.diff(knowledge.shortcut(plan), axis=0), axis=1).sum())
    steps = knowledge.executed_steps(plan, len(plan) - 1)
    assert knowledge.pace == PACE and steps == int(np.ceil(length / PACE)) > len(plan) - 1
