import numpy as np
import pytest

from cmctd.pointmaze.controller import WaypointTracker
from cmctd.pointmaze.episode import MazeEpisode as Episode
from cmctd.pointmaze.oracle import oracle_plan
from cmctd.pointmaze.paths import densify
from cmctd.pointmaze.world import cell_query, task_query


def test_densify_respects_speed_limit():
    pts = densify(np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]]), 0.2)
    assert np.allclose(pts[0], [0, 0]) and np.allclose(pts[-1], [4, 3])
    assert np.abs(np.diff(pts, axis=0)).max() <= 0.2 + 1e-9
    assert len(pts) == 1 + 20 + 15


def test_plan_at_speed_limit_is_tracked_exactly(medium):
    q = cell_query(medium, (1, 1), (2, 2))
    ep = Episode(medium, q)
    plan = densify(np.array([q.start_xy, medium.geometry.ij_to_xy((1, 2))]), 0.2)
    r = ep.follow(plan)
    assert r.steps == len(plan) - 1
    assert np.allclose(np.array(ep.path), plan, atol=1e-6)
    ep.close()


def test_controller_clips_actions():
    tracker = WaypointTracker(np.array([[0.0, 0.0], [10.0, -10.0]]))
    a = tracker.act(np.array([0.0, 0.0]))
    assert np.allclose(a, [1.0, -1.0])


def test_noise_free_protocol_and_noisy_option(medium):
    q = task_query(medium, 1)
    clean = Episode(medium, q)
    assert np.allclose(clean.start_xy, q.start_xy) and np.allclose(clean.goal_xy, q.goal_xy)
    noisy_a = Episode(medium, q, noisy=True, seed=3)
    noisy_b = Episode(medium, q, noisy=True, seed=3)
    assert not np.allclose(noisy_a.start_xy, q.start_xy)
    assert np.abs(noisy_a.start_xy - np.array(q.start_xy)).max() <= 1.0
    assert np.allclose(noisy_a.start_xy, noisy_b.start_xy) and np.allclose(noisy_a.goal_xy, noisy_b.goal_xy)
    state = np.random.get_state()[1].copy()
    Episode(medium, q, noisy=True, seed=4)
    assert np.array_equal(np.random.get_state()[1], state)  # the global RNG is left as it was


def test_oracle_reaches_goal_and_episode_limit_holds(medium):
    q = task_query(medium, 1)
    ep = Episode(medium, q, max_steps=50)
    ep.follow(oracle_plan(medium.geometry, ep.start_xy, ep.goal_xy))
    assert not ep.success and ep.steps == 50
    ep = Episode(medium, q)
    ep.follow(oracle_plan(medium.geometry, ep.start_xy, ep.goal_xy))
    assert ep.success and ep.steps < 1000
    assert np.linalg.norm(ep.xy - ep.goal_xy) <= 1.0
    there = ep.steps
    out_and_back = oracle_plan(medium.geometry, ep.xy, ep.start_xy)       # an evaluator's reading goes on past success
    ep.follow(out_and_back, max_steps=40, through_success=True)
    assert ep.steps == there + 40 and not ep.success


def test_shortcut_drops_detours_but_keeps_the_route(medium):
    from cmctd.pointmaze.maze import SAFE_CLEARANCE as CLEARANCE
    from cmctd.pointmaze.paths import shortcut

    g = medium.geometry
    route = densify(g.ij_to_xy([(1, 1), (2, 1), (2, 2), (3, 2), (3, 3)]), 0.2)  # around the wall at (2, 3)... a bend
    rng = np.random.default_rng(0)
    wiggly = route + rng.normal(0, 0.3, route.shape)
    wiggly[0], wiggly[-1] = route[0], route[-1]
    short = shortcut(g.free_space, wiggly)
    assert np.allclose(short[0], wiggly[0]) and np.allclose(short[-1], wiggly[-1])
    assert np.abs(np.diff(short, axis=0)).max() <= 0.2 + 1e-9
    assert len(short) < len(wiggly)
    assert not g.segment_hits_wall(short[:-1], short[1:]).any()
    assert (g.wall_clearance(short) >= CLEARANCE - 1e-9).all()
    # never cuts through a wall to save steps: the straight line from start to end is blocked
    assert g.segment_hits_wall(route[0], route[-1], margin=CLEARANCE)
    # and it is as fast as the agent can be on that route: steps = the physical minimum, give or take
    # the clearance it keeps beyond the agent's radius
    fewest = g.physical_min_steps(route[0], route[-1])
    assert fewest <= len(short) - 1 <= fewest + 4


# 5 x 5 with a wall block in the middle: two ways from (1, 1) to (1, 3), over the top (2 cells) or round
# the bottom (6 cells)
RING = np.array([[1, 1, 1, 1, 1],
                 [1, 0, 0, 0, 1],
                 [1, 0, 1, 0, 1],
                 [1, 0, 0, 0, 1],
                 [1, 1, 1, 1, 1]])


def test_shortcut_keeps_the_way_round_a_wall_the_plan_took():
    from cmctd.pointmaze.maze import MazeGeometry
    from cmctd.pointmaze.paths import shortcut

    g = MazeGeometry("ring", RING)
    long_way = densify(g.ij_to_xy([(1, 1), (2, 1), (3, 1), (3, 2), (3, 3), (2, 3), (1, 3)]), 0.2)
    short = shortcut(g.free_space, long_way)
    assert (short[:, 1] > g.ij_to_xy((2, 2))[1]).any()        # it still passes below the middle wall
    assert len(short) - 1 > 1.5 * g.physical_min_steps(long_way[0], long_way[-1])
    assert len(short) < len(long_way)
    top = shortcut(g.free_space, densify(g.ij_to_xy([(1, 1), (1, 2), (1, 3)]), 0.2))
    assert len(top) - 1 <= g.physical_min_steps(long_way[0], long_way[-1]) + 4


def test_shortcut_of_a_plan_through_a_wall_keeps_its_points():
    from cmctd.pointmaze.maze import MazeGeometry
    from cmctd.pointmaze.paths import corridor, shortcut, straight_shortcut

    g = MazeGeometry("ring", RING)
    through = densify(g.ij_to_xy([(1, 1), (3, 3)]), 0.2)           # straight through the middle block
    assert g.free_space.fastest_path(through[0], through[-1], corridor(g.free_space, through)) is None
    assert np.array_equal(shortcut(g.free_space, through), straight_shortcut(g.free_space, through))
    assert np.allclose(shortcut(g.free_space, through)[[0, -1]], through[[0, -1]])


def test_a_shortcut_with_clearance_keeps_farther_from_walls_where_it_can(medium):
    """`clearance` (the ant's) keeps the path that much farther inside the safe free space round the bend;
    where the plan's ends lie nearer the walls than that, it still joins them."""
    from cmctd.pointmaze.paths import resample, shortcut

    g = medium.geometry
    route = densify(g.ij_to_xy([(1, 1), (2, 1), (2, 2), (3, 2), (3, 3)]), 0.2)
    tight, clear = (shortcut(g.free_space, route, clearance=c) for c in (0.0, 0.5))
    inner = lambda p: g.wall_clearance(p[5:-5]).min()  # noqa: E731
    assert inner(clear) >= inner(tight) + 0.3
    assert np.allclose(clear[[0, -1]], route[[0, -1]])
    # the same route at another pace: every point `spacing` along it, its ends kept
    paced = resample(clear, 0.14)
    steps = np.linalg.norm(np.diff(paced, axis=0), axis=1)
    assert np.allclose(paced[[0, -1]], clear[[0, -1]]) and steps.max() <= 0.14 + 1e-9 and np.median(steps) == pytest.approx(0.14)


def test_the_evaluator_counts_executed_plans_through_a_wall_of_the_env_map(medium):
    from cmctd.planning.family import PlannerDefaults, Setup
    from cmctd.pointmaze.family import FAMILY

    g = medium.geometry
    setup = Setup(FAMILY, "pointmaze-medium", medium, None, None, PlannerDefaults(guidance=(1.0,)))
    q = cell_query(medium, (1, 2), (1, 5))
    ep = Episode(medium, q)
    assert FAMILY.plan_checks(setup, ep) == {"executed_plans": 0, "plans_through_walls": 0}
    ep.follow(densify(np.array([q.start_xy, g.ij_to_xy((1, 1))]), 0.2))              # along the free row
    ep.follow(densify(np.array([ep.xy, g.ij_to_xy((1, 5))]), 0.2), max_steps=30)     # straight through (1, 3)
    assert FAMILY.plan_checks(setup, ep) == {"executed_plans": 2, "plans_through_walls": 1}
    ep.close()
