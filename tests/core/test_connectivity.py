"""The Distributed Composer's connectivity graph: plans that pass an origin become edges, stitched into
the shortest plan."""

import numpy as np

from cmctd.search.connectivity import ConnectivityGraph


def test_graph_connects_plans_that_pass_an_origin_and_synthesises_the_shortest_stitch():
    origins = np.array([[0.0, 0.0], [4.0, 0.0], [8.0, 0.0]])
    g = ConnectivityGraph(np.vstack([origins, [[12.0, 0.0]]]), epsilon=1.0, reversible=False, sinks={3})
    line = lambda a, b, n: np.linspace(a, b, n)  # noqa: E731
    assert g.add_plan(0, line([0, 0], [4.5, 0], 46)) == [1]          # passes origin 1 within 1.0
    assert g.graph.edges[0, 1]["cost"] == 31                           # cut at its first frame within ε
    assert g.synthesize(0, 3) is None
    g.add_plan(1, line([4, 0], [12, 0], 81))                           # origin 1 -> 2 and -> goal
    s = g.synthesize(0, 3)
    assert s.path == [0, 1, 3] and s.steps == 31 + 71
    assert np.allclose(s.plan[0], origins[0]) and np.linalg.norm(s.plan[-1] - [12, 0]) < 1.0
    g.add_plan(0, line([0, 0], [12, 0], 61))                           # a direct, shorter plan wins
    assert g.synthesize(0, 3).path == [0, 3]


def test_reversible_edges_let_a_plan_through_the_start_connect_it():
    origins = np.array([[0.0, 0.0], [-4.0, 0.0]])
    plan = np.linspace([-4.0, 0.0], [8.0, 0.0], 61)                   # tree 1 passes the start on its way
    points = np.vstack([origins, [[8.0, 0.0]]])
    one_way = ConnectivityGraph(points, reversible=False, sinks={2})
    one_way.add_plan(1, plan)
    assert one_way.synthesize(0, 2) is None
    both = ConnectivityGraph(points, reversible=True, sinks={2})
    both.add_plan(1, plan)
    s = both.synthesize(0, 2)
    assert s.path == [0, 1, 2]
    assert np.abs(np.diff(s.plan, axis=0)).max() <= 1.0                # the stitch hops less than ε


def test_epsilon_stitches_origins_but_the_goal_is_reached_at_the_arrival_radius():
    """ε decides which origins a plan connects; the goal (a sink) is reached within its own radius, so a
    wide ε does not let a stitched plan end short of the goal, and a narrow one does not lose an arrival."""
    points = np.array([[0.0, 0.0], [4.0, 0.0], [12.0, 0.0]])
    wide = ConnectivityGraph(points, epsilon=2.0, reversible=False, sinks={2}, sink_radius=1.0)
    assert wide.add_plan(0, np.linspace([0.0, 1.5], [10.5, 1.5], 50)) == [1]   # 1.5 off origin 1; 1.5 off the goal
    assert wide.synthesize(0, 2) is None
    narrow = ConnectivityGraph(points, epsilon=0.5, reversible=False, sinks={2}, sink_radius=1.0)
    assert narrow.add_plan(0, np.linspace([0.0, 0.8], [12.0, 0.8], 50)) == [2]  # 0.8 off both: only the goal
    assert np.linalg.norm(narrow.synthesize(0, 2).plan[-1] - points[2]) < 1.0
