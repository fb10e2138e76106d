"""Novelty (the authors' released code's exploration rule): new ground scores, waiting and going back do
not, and the Online Composer's tree under `progress="novelty"` keeps the most novel plan and values a
node by its path's novelty."""

import numpy as np
import pytest

from cmctd.pointmaze.knowledge import from_geometry
from cmctd.pointmaze.maze import MazeGeometry
from cmctd.pointmaze.reward import score_plans
from cmctd.search.novelty import CAP, novel_length, novelty_value
from cmctd.search.tree import SearchSpec, SearchTree

OPEN = np.array([[1, 1, 1, 1, 1],
                 [1, 0, 0, 0, 1],
                 [1, 0, 0, 0, 1],
                 [1, 0, 0, 0, 1],
                 [1, 1, 1, 1, 1]])


def line(a, b, n=51):
    return np.linspace(a, b, n)


def test_new_ground_counts_and_waiting_going_back_and_visited_ground_do_not():
    out = line([0.0, 0.0], [10.0, 0.0])
    there_and_back = np.concatenate([out, out[::-1][1:]])
    still = np.zeros((51, 2))
    origin = np.zeros((1, 2))
    gains = [novel_length(p[None], origin)[0] for p in (out, there_and_back, still)]
    assert gains[0] == pytest.approx(9.0, abs=0.25)          # all but the first unit round the start
    assert gains[1] == pytest.approx(gains[0], abs=0.6)      # the way back is ground already covered
    assert gains[2] == 0.0
    assert novel_length(out[None], out)[0] == 0.0            # the branch has been there before
    values = novelty_value(np.array([0.0, 5.0, 50.0, 1e6]))
    assert values[0] == 0.0 and np.all(np.diff(values) > 0) and values[-1] <= CAP


class ThreeWaySampler:
    """Rows by turn: a short step toward the target and a wait there (ends nearest it), a long run
    sideways (the most new ground), a wait in place."""

    horizon = 20
    frame_stack = 5

    def __init__(self):
        self.outputs = []

    def sample_many(self, calls):
        out = []
        for call in calls:
            r = call.request
            toward = (r.targets - r.starts) / np.linalg.norm(r.targets - r.starts, axis=-1, keepdims=True)
            side = np.stack([-toward[:, 1], toward[:, 0]], axis=-1)
            t = np.arange(self.horizon + 1)[None, :, None] / self.horizon
            kind = np.arange(len(r))[:, None, None] % 3
            step = np.where(kind == 0, 1.5 * np.minimum(2 * t, 1.0) * toward[:, None],
                            np.where(kind == 1, 3.5 * t * side[:, None], 0.0 * t))
            out.append(r.starts[:, None] + step)
        self.outputs.extend(out)
        return out


def test_novelty_tree_keeps_the_most_novel_plan_and_values_nodes_by_their_path():
    g = MazeGeometry("open", OPEN)
    knowledge = from_geometry(g)
    start, goal = (4.0, 4.0), (4.0, -40.0)          # the target far beyond the top wall: nothing arrives
    spec = SearchSpec(target=goal, guidance=(0.0, 1.0, 4.0), samples=6, progress="novelty", uct_c=0.01,
                      fast_replanning=False)
    tree = SearchTree(knowledge, start, spec)
    sampler = ThreeWaySampler()
    kids = tree.expand(0, sampler, np.random.default_rng(0))
    assert len(kids) == 2
    for slot, kid in enumerate(kids):
        plans = sampler.outputs[slot]
        assert np.array_equal(tree.nodes[kid].segment, plans[1])          # the sideways run, not the nearest
        gain = novelty_value(novel_length(plans, tree.plan(0)))
        assert gain[1] == gain.max() > gain[0] > gain[2] == 0.0
        assert tree.nodes[kid].novelty == pytest.approx(gain[1])
    # the straight-line search keeps the plan that ends nearest the target instead
    straight = SearchTree(knowledge, start, SearchSpec(target=goal, guidance=(0.0, 1.0, 4.0), samples=6,
                                                       progress="straight", fast_replanning=False))
    first = straight.expand(0, ThreeWaySampler(), np.random.default_rng(0))[0]
    assert straight.nodes[first].segment[-1][1] < 4.0
    # a grandchild adds its own new ground to its parent's; without a rollout, that is its reward
    grand = tree.expand(kids[0], sampler, np.random.default_rng(1))
    for kid in grand:
        own = novelty_value(novel_length(tree.nodes[kid].segment[None], tree.plan(kids[0])))[0]
        assert tree.nodes[kid].novelty == pytest.approx(tree.nodes[kids[0]].novelty + own)
    assert tree.simulate(grand, sampler, np.random.default_rng(2)) == [tree.nodes[k].novelty for k in grand]


def test_novelty_selects_with_its_small_uct_constant_wherever_the_spec_is_built():
    from dataclasses import replace

    from cmctd.planning.registry import search_spec
    from cmctd.planning.settings import PlannerSettings
    from cmctd.search import novelty
    from cmctd.search.tree import UCT_C

    spec = SearchSpec(target=(1.0, 0.0), guidance=(0.0,), progress="novelty")
    assert spec.exploration == novelty.UCT_C
    assert replace(spec, progress="free").exploration == UCT_C       # the constant follows the rule
    assert replace(spec, uct_c=0.5).exploration == 0.5                # an explicit one wins

    class Defaults:
        guidance, tolerance, horizon, progress = (0.0, 1.0), 1.0, 1000, None

    class Setup:
        defaults = Defaults()

        class model:
            class config:
                state_dim = 2

    assert search_spec(Setup(), PlannerSettings(progress="novelty")).exploration == novelty.UCT_C
    assert search_spec(Setup(), PlannerSettings()).exploration == UCT_C
