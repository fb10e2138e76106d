"""The Online Composer's tree: UCT and backup on a hand-built tree, stitching, stopping, a search."""

import math

import numpy as np
import pytest

from tests.line_sampler import LineSampler

from cmctd.pointmaze.knowledge import from_geometry
from cmctd.pointmaze.maze import MazeGeometry
from cmctd.search.tree import Node, SearchSpec, SearchTree

# a corridor of four free cells and a U-shaped maze, world xy = (4j - 4, 4i - 4)
CORRIDOR = np.array([[1, 1, 1, 1, 1, 1],
                     [1, 0, 0, 0, 0, 1],
                     [1, 1, 1, 1, 1, 1]])
U_MAZE = np.array([[1, 1, 1, 1, 1],
                   [1, 0, 0, 0, 1],
                   [1, 1, 1, 0, 1],
                   [1, 0, 0, 0, 1],
                   [1, 1, 1, 1, 1]])


def spec(target, **kw):
    return SearchSpec(target=target, guidance=(0.0, 1.0, 4.0), samples=12, **kw)


def test_uct_selection_and_max_backup_on_hand_built_tree():
    g = MazeGeometry("corridor", CORRIDOR)
    tree = SearchTree(from_geometry(g), (0.0, 0.0), spec((12.0, 0.0), children=2))
    seg = np.zeros((2, 2))
    tree.nodes += [Node(0, seg, 1, visits=10, value=0.5), Node(0, seg, 1, visits=2, value=0.3)]
    tree.nodes[0].children = [1, 2]
    tree.nodes[0].visits = 12
    # UCT: 0.5 + sqrt(2) sqrt(ln 12 / 10) = 1.20 vs 0.3 + sqrt(2) sqrt(ln 12 / 2) = 1.87
    assert tree.uct(1, 12) == pytest.approx(0.5 + math.sqrt(2) * math.sqrt(math.log(12) / 10))
    assert tree.select() == 2
    tree.nodes[2].visits = 200
    assert tree.select() == 1
    tree.nodes.append(Node(1, seg, 2))
    tree.nodes[1].children = [3]
    tree.backpropagate(3, 0.9)
    assert [tree.nodes[i].visits for i in (3, 1, 0)] == [1, 11, 13]
    assert [tree.nodes[i].value for i in (3, 1, 0)] == [0.9, 0.9, 0.9]
    tree.backpropagate(3, 0.2)  # max backup: a worse rollout lowers nothing
    assert tree.nodes[1].value == 0.9 and tree.nodes[2].value == 0.3


def test_unvisited_child_first_and_full_nodes_skipped():
    g = MazeGeometry("corridor", CORRIDOR)
    tree = SearchTree(from_geometry(g), (0.0, 0.0), spec((12.0, 0.0), children=1))
    seg = np.zeros((2, 2))
    tree.nodes.append(Node(0, seg, 1, visits=5, value=0.9))
    tree.nodes[0].children = [1]
    tree.nodes[0].visits = 5
    assert tree.select() == 1  # root is full (one child allowed), descend to the child


def test_stitching_conditions_children_on_parent_end():
    g = MazeGeometry("corridor", CORRIDOR)
    sampler = LineSampler()
    tree = SearchTree(from_geometry(g), (0.0, 0.0), spec((12.0, 0.0), fast_replanning=False, budget=3))
    tree.grow(sampler, np.random.default_rng(0))
    assert tree.expansions == 3
    for index, node in enumerate(tree.nodes[1:], start=1):
        parent_end = tree.nodes[node.parent].segment[-1]
        assert np.allclose(node.segment[0], parent_end)                    # continuity
        plan = tree.plan(index)
        assert np.abs(np.diff(plan, axis=0)).max() <= 0.2 + 1e-9            # within the speed limit
    # the second-level expansion saw the parent's tail as its history
    deep = [h for h in sampler.histories if h is not None and not np.allclose(h[0, 0], h[0, -1])]
    assert deep, "a child's request must carry its parent's frames"


def test_two_hop_task_needs_two_plans_and_stops_at_goal():
    g = MazeGeometry("corridor", CORRIDOR)
    sampler = LineSampler()
    goal = (7.0, 0.0)   # 7 away: one 20-step plan covers 4
    one = SearchTree(from_geometry(g), (0.0, 0.0), spec(goal, max_concat=1, budget=20))
    one.grow(sampler, np.random.default_rng(1))
    assert not one.result().success
    tree = SearchTree(from_geometry(g), (0.0, 0.0), spec(goal, budget=50))
    tree.grow(sampler, np.random.default_rng(1))
    r = tree.result()
    assert r.success and r.reason == "reached"
    assert np.linalg.norm(r.plan[-1] - np.array(goal)) <= 1.0
    assert tree.nodes[tree.goal_node].depth >= 2
    assert r.expansions < 50           # stopped at the goal, not at the budget
    assert not g.segment_hits_wall(r.plan[:-1], r.plan[1:]).any()


@pytest.mark.parametrize("adopt", [True, False])
def test_an_arriving_rollout_joins_the_tree_only_when_adopted(adopt):
    """Adopted (the default, our addition), an arriving rollout's plans hang under its node and the search
    ends with them, so the tree holds more nodes than it expanded; not adopted (the paper's rule), a
    rollout only scores its node and the search ends when an expansion's own plan arrives."""
    g = MazeGeometry("corridor", CORRIDOR)
    tree = SearchTree(from_geometry(g), (0.0, 0.0), spec((11.0, 0.0), budget=50, adopt_rollouts=adopt))
    tree.grow(LineSampler(), np.random.default_rng(1))
    r = tree.result()
    assert r.success and np.linalg.norm(r.plan[-1] - np.array((11.0, 0.0))) <= 1.0
    if adopt:
        assert len(tree.nodes) - 1 > tree.expansions
    else:
        assert len(tree.nodes) - 1 <= tree.expansions and tree.nodes[tree.goal_node].depth >= 2


def test_search_finds_way_around_a_wall():
    g = MazeGeometry("u", U_MAZE)
    start, goal = g.ij_to_xy((1, 1)), g.ij_to_xy((3, 1))    # straight line crosses the wall row 2
    tree = SearchTree(from_geometry(g), start, spec(tuple(goal), budget=200, max_concat=10))
    tree.grow(LineSampler(), np.random.default_rng(0))
    r = tree.result()
    assert r.success
    assert not g.segment_hits_wall(r.plan[:-1], r.plan[1:]).any()
    assert g.is_free(r.plan, radius=1e-9).all()


def test_budget_and_determinism():
    g = MazeGeometry("u", U_MAZE)
    start, goal = g.ij_to_xy((1, 1)), g.ij_to_xy((3, 1))
    runs = []
    for _ in range(2):
        tree = SearchTree(from_geometry(g), start, spec(tuple(goal), budget=3))
        tree.grow(LineSampler(), np.random.default_rng(4))
        runs.append(tree)
    assert runs[0].expansions == 3 and runs[0].result().reason == "budget"
    assert all(np.array_equal(a.segment, b.segment) for a, b in zip(runs[0].nodes, runs[1].nodes))


class RecordingSampler(LineSampler):
    """Keeps every batch of candidates it returned."""

    def __init__(self):
        super().__init__()
        self.outputs = []

    def sample_many(self, calls):
        out = super().sample_many(calls)
        self.outputs.extend(out)
        return out


@pytest.mark.parametrize("greedy", [0, 1, 2])
def test_greedy_children_take_the_candidate_that_ends_nearest(greedy):
    from cmctd.pointmaze.reward import score_plans

    g = MazeGeometry("corridor", CORRIDOR)
    goal = (12.0, 0.0)                  # 12 away, a plan covers 4: no candidate arrives
    picked_nearest = []
    for seed in range(6):
        sampler = RecordingSampler()
        tree = SearchTree(from_geometry(g), (0.0, 0.0), spec(goal, greedy_children=greedy, fast_replanning=False))
        kids = tree.expand(0, sampler, np.random.default_rng(seed))
        assert len(kids) == 2
        for slot, kid in enumerate(kids):
            plans = sampler.outputs[slot]
            scores = score_plans(from_geometry(g), plans, np.array(goal), distance=tree.distance)
            nearest = int(np.argmin(np.where(scores.valid, scores.final_distance, np.inf)))
            is_nearest = np.array_equal(tree.nodes[kid].segment, plans[nearest])
            if slot < greedy:
                assert is_nearest
            else:
                picked_nearest.append(is_nearest)
    if picked_nearest:
        assert not all(picked_nearest)          # the other children are drawn at random among valid plans


def test_maze_progress_rewards_going_round_the_wall():
    g = MazeGeometry("u", U_MAZE)
    start, goal = g.ij_to_xy((1, 1)), g.ij_to_xy((3, 1))
    bend = g.ij_to_xy((1, 3))           # further from the goal in a straight line, nearer along the maze
    maze = SearchTree(from_geometry(g), start, spec(tuple(goal)))
    straight = SearchTree(from_geometry(g), start, spec(tuple(goal), progress="straight"))
    assert maze._progress_reward(bend) > 0.25
    assert straight._progress_reward(bend) == 0.0
    with pytest.raises(ValueError, match="progress"):
        SearchTree(from_geometry(g), start, spec(tuple(goal), progress="sideways"))


def test_a_kept_plan_does_not_hold_its_batch():
    """A node keeps its own plan, not a view of the whole sampled batch (which would keep every
    candidate of every expansion alive)."""
    from cmctd.search.reward import PlanScores

    plans = np.zeros((30, 50, 4))
    z = np.zeros(30)
    for end in (None, np.full(30, 9)):
        kept = PlanScores(z, z > 0, z, z, z, end=end).kept(plans, 3)
        assert not np.shares_memory(kept, plans) and len(kept) == (50 if end is None else 10)


def test_mctd_subplans_keep_part_of_each_plan_and_stay_within_one_plan():
    """MCTD's tree (`subplan`): a node keeps the first `subplan` steps of its sampled plan, a rollout that
    arrives past the one plan's horizon is no goal, and a target within it is reached through subplans."""
    g = MazeGeometry("corridor", CORRIDOR)
    sampler = LineSampler()                                   # 20-step plans, 0.2 per step
    far = SearchTree(from_geometry(g), (0.0, 0.0), spec((12.0, 0.0), subplan=5, max_concat=4, full_horizon=20,
                                                        budget=40))
    far.grow(sampler, np.random.default_rng(0))
    assert len(far.nodes) > 1 and all(len(n.segment) == 6 for n in far.nodes[1:])
    assert not far.result().success                           # 12 away: 60 steps, past the 20-step plan
    near = SearchTree(from_geometry(g), (0.0, 0.0), spec((3.0, 0.0), subplan=5, max_concat=4, full_horizon=20,
                                                         budget=40))
    near.grow(sampler, np.random.default_rng(0))
    result = near.result()
    assert result.success and len(result.plan) - 1 <= 20
    whole = SearchTree(from_geometry(g), (0.0, 0.0), spec((12.0, 0.0), max_concat=4, budget=40))
    whole.grow(sampler, np.random.default_rng(0))
    assert whole.result().success                             # the composers' tree stitches whole plans


def test_recalled_rows_and_sampled_rows_merge_in_the_requests_order():
    """A plan cache's answer (`Recalled`): the rows it answered keep their places among the sampled ones,
    shorter plans held at their last frame; the rest of the request keeps exactly the other rows."""
    from cmctd.diffusion.request import make_request
    from cmctd.search.objective import Recalled

    starts = np.arange(8.0).reshape(4, 2)
    request = make_request(starts, starts + 1, np.array([0.1, 0.2, 0.3, 0.4]), "goal", dim=2)
    recalled = Recalled.of(request, [np.zeros((3, 2)), None, np.ones((5, 2)), None])
    np.testing.assert_array_equal(recalled.rest.starts, starts[[1, 3]])
    np.testing.assert_array_equal(recalled.rest.scales, [0.2, 0.4])
    assert recalled.rest.kinds == (request.kinds[1], request.kinds[3])
    sampled = np.stack([np.full((4, 2), 7.0), np.full((4, 2), 9.0)])
    merged = recalled.merge(sampled)
    assert merged.shape == (4, 5, 2)
    np.testing.assert_array_equal(merged[0], np.zeros((5, 2)))
    np.testing.assert_array_equal(merged[1], np.full((5, 2), 7.0))
    np.testing.assert_array_equal(merged[2], np.ones((5, 2)))
    np.testing.assert_array_equal(merged[3], np.full((5, 2), 9.0))
    assert Recalled.of(request, [None] * 4) is None
    assert Recalled.of(request, [np.zeros((3, 2))] * 4).rest is None
