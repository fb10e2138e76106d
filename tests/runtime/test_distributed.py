"""The Distributed Composer's pieces without Ray: tree worker, search and the canonical reading order of
the trees' reports, on an S-shaped maze with the line sampler (`s_job`, shared by the Ray and cluster tests)."""

from dataclasses import replace

import numpy as np

from tests.line_sampler import LineSampler

from cmctd.pointmaze.knowledge import from_geometry
from cmctd.pointmaze.maze import MazeGeometry
from cmctd.search.tree import SearchSpec
from cmctd.runtime.backend import LocalBackend
from cmctd.runtime.distributed import distributed_job
from cmctd.runtime.graph_search import SearchSettings, run_search
from cmctd.runtime.trees import LocalTrees
from cmctd.runtime.tree_worker import TreeWorker

# an S-shaped maze: the start (1,1) and goal (5,1) are 16 apart in a straight line but ~48 along the maze
S_MAZE = np.array([[1, 1, 1, 1, 1, 1, 1],
                   [1, 0, 0, 0, 0, 0, 1],
                   [1, 1, 1, 1, 1, 0, 1],
                   [1, 0, 0, 0, 0, 0, 1],
                   [1, 0, 1, 1, 1, 1, 1],
                   [1, 0, 0, 0, 0, 0, 1],
                   [1, 1, 1, 1, 1, 1, 1]])
GEOMETRY = MazeGeometry("s", S_MAZE)
KNOWLEDGE = from_geometry(GEOMETRY)


def s_job(seed=0, iterations=60, **kw):
    g = GEOMETRY
    start, goal = g.ij_to_xy((1, 1)), g.ij_to_xy((5, 1))
    origins = np.stack([start] + [g.ij_to_xy(c) for c in [(1, 5), (3, 5), (3, 1), (5, 5)]])
    spec = SearchSpec(target=tuple(goal), guidance=(0.0, 1.0, 4.0), samples=12, budget=2 * iterations, max_concat=6)
    settings = SearchSettings(iterations=iterations, per_call=2, **kw)
    return distributed_job(f"s-{seed}", KNOWLEDGE, origins, goal, spec, seed, settings)


def test_worker_stop_before_start_and_deterministic_replay():
    job = s_job().trees[0]
    worker = TreeWorker(LineSampler())
    worker.stop(5)
    assert worker.grow(0, job, 0, 2, run_id=5).stopped              # a stop that came first still stops
    assert worker.tree is None
    reports = [worker.grow(0, job, r, 2, run_id=6).plans for r in range(3)]
    fresh = TreeWorker(LineSampler())                                 # e.g. a restarted actor
    replayed = fresh.grow(0, job, 2, 2, run_id=6).plans               # asked for round 2 straight away
    assert len(replayed) == len(reports[2]) and all(np.array_equal(a, b) for a, b in zip(replayed, reports[2]))


def test_distributed_search_in_process_reaches_goal_and_is_deterministic():
    a = run_search(s_job(seed=1), LocalTrees(LineSampler()), run_id=1)
    b = LocalBackend(LineSampler()).search(s_job(seed=1))
    assert a.success and a.reason == "fits" and a.plan_steps <= 1000
    assert a.path[0] == 0 and a.path[-1] == 5
    assert np.linalg.norm(a.plan[-1] - GEOMETRY.ij_to_xy((5, 1))) < 1.0
    assert np.array_equal(a.plan, b.plan) and a.edges == b.edges
    assert not GEOMETRY.segment_hits_wall(a.plan[:-1], a.plan[1:]).any()


def test_search_stops_at_the_first_plan_that_fits():
    full = run_search(s_job(seed=1), LocalTrees(LineSampler()), run_id=1)
    # the same search with a length limit nothing can meet runs every tree to its cap
    capped = run_search(s_job(seed=1, full_horizon=10), LocalTrees(LineSampler()), run_id=1)
    assert full.success and not capped.success and capped.reason in ("too long", "no path")
    assert full.expansions < capped.expansions


def test_canonical_reports_keep_only_the_next_rounds_started():
    from cmctd.runtime.tree_worker import TreeReport
    from cmctd.runtime.trees import canonical_reports

    class Pool:
        """Records what is started and what is outstanding; tree 1 is done after its first round."""

        lookahead = 2

        def __init__(self):
            self.started, self.outstanding, self.most = [], set(), 0

        def submit(self, index, job, round_, iterations, run_id):
            self.started.append((round_, index))
            self.outstanding.add((round_, index))
            self.most = max(self.most, len(self.outstanding))
            return round_, index

        def result(self, handle, index, round_):
            self.outstanding.discard(handle)
            return TreeReport(index, round_, [], done=index == 1)

    pool = Pool()
    read = [(rep.round, rep.tree) for rep in canonical_reports(pool, [None] * 4, 3, 1, run_id=1)]
    assert read == [(0, 0), (0, 1), (0, 2), (0, 3), (1, 0), (1, 2), (1, 3), (2, 0), (2, 2), (2, 3)]
    assert pool.most <= 1 + pool.lookahead                        # never more than the next rounds started
    assert (1, 1) not in pool.started and (2, 1) not in pool.started     # none for a tree that is done


def test_length_limit_counts_the_steps_the_agent_will_take():
    """The point executes the stitched plan's shortcut at top speed, so its steps are the shortcut's. A
    body slower than its plans (the ant's pace): a stitched plan that fits L in plan steps but not in the
    steps its route takes at that pace does not end the search, nor counts as a success."""
    plain = run_search(s_job(seed=1), LocalTrees(LineSampler()), run_id=1)
    assert plain.success and plain.executed_steps == len(KNOWLEDGE.shortcut(plain.plan)) - 1 < plain.plan_steps
    route = KNOWLEDGE.shortcut(plain.plan)
    length = float(np.linalg.norm(np.diff(route, axis=0), axis=1).sum())
    pace = length / 2000                                    # the route takes 2000 steps at this pace
    slow = replace(s_job(seed=1), knowledge=replace(KNOWLEDGE, pace=pace))
    found = run_search(slow, LocalTrees(LineSampler()), run_id=2)
    assert not found.success and found.reason == "too long"
    assert found.plan_steps <= 1000 < found.executed_steps
    assert replace(KNOWLEDGE, pace=pace).executed_steps(plain.plan, 1) == int(np.ceil(length / pace))


class _ScriptedTrees:
    """A tree pool whose reports are given plans: tree 0 (at the start) reaches the goal the long way in
    round 0; tree 1 (at the midpoint) reports the short way in round 0 (it passes the start, and the
    crossing connects backwards too); round 1 has nothing."""

    lookahead = 0

    def __init__(self, plans):
        self.plans = plans
        self.asked: list[tuple[int, int]] = []

    def submit(self, index, job, round_, iterations, run_id):
        return index, round_

    def result(self, handle, index, round_):
        from cmctd.runtime.tree_worker import TreeReport

        self.asked.append((index, round_))
        return TreeReport(index, round_, self.plans.get((index, round_), []), done=False)

    def stop(self, run_id):
        pass


def _line(a, b, steps):
    return np.linspace(a, b, steps + 1)


def test_the_rest_of_the_round_is_read_and_the_shortest_fitting_plan_kept():
    """The first plan that fits is about 400 steps the long way; a later report of the same round gives
    about 100 the short way: kept by default, not with the paper's first fit; the next round is not read."""
    from cmctd.runtime.graph_search import GraphSearchJob

    start, middle, goal = np.array([0.0, 0.0]), np.array([5.0, 0.0]), np.array([10.0, 0.0])
    detour = np.concatenate([_line(start, [0.0, 20.0], 200), _line([0.0, 20.0], goal, 200)[1:]])
    plans = {(0, 0): [detour], (1, 0): [_line(middle, start, 50), _line(middle, goal, 50)]}
    points = np.stack([start, middle, goal])
    for finish in (True, False):
        job = GraphSearchJob("scripted", points, 0, 2, [None, None], [0, 1],
                             SearchSettings(iterations=4, per_call=2, finish_round=finish))
        trees = _ScriptedTrees(plans)
        found = run_search(job, trees, run_id=1)
        assert found.success and found.first_fit_steps > 380           # plans are cut where they come within ε
        assert found.executed_steps < 100 if finish else found.executed_steps == found.first_fit_steps
        assert found.path == ([0, 1, 2] if finish else [0, 2])
        assert trees.asked == ([(0, 0), (1, 0)] if finish else [(0, 0)])


def test_without_the_shortcut_the_length_limit_counts_the_plan_steps():
    """A composer that executes its stitched plan as planned (`shortcut=False`) counts that plan's steps
    against the length limit, not the steps of a shortcut it does not take."""
    from cmctd.planning.episode import FollowResult
    from cmctd.runtime.distributed import DistributedComposer

    template = s_job(seed=1)
    start, goal = template.points[0], template.points[-1]

    class Episode:
        states, target, done, steps_left = [start], goal, False, 1000

        def follow(self, plan):
            return FollowResult(len(plan) - 1, False)

    stats = {}
    for shortcut in (True, False):
        composer = DistributedComposer(LocalBackend(LineSampler()), template.points[1:-1], template.trees[0].spec,
                                       KNOWLEDGE, template.settings, shortcut=shortcut)
        stats[shortcut] = composer.solve(Episode(), np.random.default_rng(0)).stats
        assert stats[shortcut]["search_success"]
    assert stats[False]["expected_steps"] == stats[False]["plan_steps"]
    assert stats[True]["expected_steps"] < stats[True]["plan_steps"]
