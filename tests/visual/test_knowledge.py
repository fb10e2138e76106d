"""What a visual planner knows: never the map (the same plans from the same frames with a poisoned map)."""

import numpy as np
import pytest

from tests.tiny_visual import family_setup


@pytest.mark.parametrize("name", ["online", "distributed", "preplan"])
def test_a_visual_planner_never_reads_the_map(tiny, monkeypatch, name):
    """The same seed plans the same from the same frames when the world's map is poisoned (a read of it
    fails)."""
    from tests.pointmaze.test_knowledge import poisoned

    from cmctd.cluster.composers import RuntimeOptions, make_composer
    from cmctd.planning.settings import PlannerSettings
    from cmctd.runtime.graph_search import SearchSettings
    from cmctd.visual.world import VisualWorld
    from cmctd.visual.episode import VisualEpisode
    from cmctd.pointmaze.world import task_query

    world, files = tiny
    query = task_query(world.world, 1)
    few = SearchSettings(iterations=2, per_call=1)
    options = RuntimeOptions(backend="inprocess", graph=files["graph"], dc=few, query=few)

    def plans():
        settings = PlannerSettings(budget=2, samples=4)
        setup = family_setup(files, settings)
        planner = make_composer(name, setup, settings, options)
        episode = VisualEpisode(world, query, setup.extras["vision"], max_steps=8, seed=0)
        planner.solve(episode, np.random.default_rng(0))
        episode.close()
        return episode.plans

    before = plans()
    blind = poisoned(world.world)                     # any read of its map fails the test
    monkeypatch.setattr(VisualWorld, "world", property(lambda self: blind))
    after = plans()
    assert len(before) == len(after) and all(np.array_equal(a, b) for a, b in zip(before, after))
