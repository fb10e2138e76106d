"""The visual Distributed Composer on an embedded single-node Ray: the in-process plan."""

import numpy as np
import pytest

from tests.tiny_visual import family_setup


def test_visual_distributed_composer_plans_the_same_on_both_back_ends(tiny):
    """Tree actors, coordinator and a model-server actor built from the visual planner's files (an
    embedded single-node Ray) find the in-process plan for the same seed."""
    pytest.importorskip("ray")
    from cmctd.cluster.composers import RuntimeOptions, make_composer
    from cmctd.planning.settings import PlannerSettings
    from cmctd.runtime.graph_search import SearchSettings
    from cmctd.visual.episode import VisualEpisode
    from cmctd.pointmaze.world import task_query

    world, files = tiny
    query = task_query(world.world, 1)
    plans = {}
    for backend in ("inprocess", "ray"):
        options = RuntimeOptions(backend=backend, dc=SearchSettings(iterations=2, per_call=1))
        settings = PlannerSettings(samples=4)
        setup = family_setup(files, settings)
        planner = make_composer("distributed", setup, settings, options)
        episode = VisualEpisode(world, query, setup.extras["vision"], max_steps=6, seed=0)
        try:
            planner.prepare()
            stats = planner.solve(episode, np.random.default_rng(0)).stats
            if backend == "ray":
                assert "ray" in planner.runtime_summary()["runtime"].lower()
        finally:
            planner.close()
            episode.close()
        plans[backend] = (episode.plans, stats["expansions"])
    (local, k_local), (remote, k_remote) = plans["inprocess"], plans["ray"]
    assert len(local) == len(remote) > 0 and all(np.array_equal(a, b) for a, b in zip(local, remote))
    assert k_local == k_remote > 0
