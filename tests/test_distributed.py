"""The Distributed Composer's pieces without Ray: connectivity graph, tree worker, search, batching."""

import asyncio

import numpy as np
from line_sampler import LineSampler

from cmctd.search.connectivity import ConnectivityGraph
from cmctd.pointmaze.knowledge import from_geometry
from cmctd.pointmaze.maze import MazeGeometry
from cmctd.diffusion.request import candidates_request
from cmctd.diffusion.sampler import SampleCall
from cmctd.search.tree import SearchSpec
from cmctd.runtime.backend import LocalBackend
from cmctd.runtime.batching import RequestBatcher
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


class CountingSampler(LineSampler):
    def __init__(self, delay: float = 0.0):
        super().__init__(delay)
        self.batch_sizes = []
        self.batch_schedules = []
        self.batch_keys = []

    def sample_many(self, calls):
        self.batch_sizes.append(len(calls))
        self.batch_schedules.append({(c.steps, c.jump) for c in calls})
        self.batch_keys.append([c.priority for c in calls])
        return super().sample_many(calls)


def test_batcher_merges_concurrent_calls_and_keeps_each_result():
    request = candidates_request([[0.0, 0.0]], (8.0, 0.0), (0.0, 1.0), 4)
    calls = [SampleCall(request, seed, 10) for seed in range(6)]
    sampler = CountingSampler()
    batcher = RequestBatcher(sampler)

    async def main():
        return await asyncio.gather(*(batcher.sample(c) for c in calls))

    merged = asyncio.run(main())
    assert sampler.batch_sizes[0] > 1 and sum(sampler.batch_sizes) == 6 and len(sampler.batch_sizes) < 6
    direct = LineSampler().sample_many(calls)
    assert all(np.array_equal(m, d) for m, d in zip(merged, direct))
    assert batcher.stats()["calls"] == 6


def test_batcher_passes_hold_one_schedule_oldest_first_within_the_row_cap():
    request = candidates_request([[0.0, 0.0]], (8.0, 0.0), (0.0, 1.0), 4)
    calls = [SampleCall(request, seed, 10, jump=1 + seed % 2) for seed in range(8)]   # two schedules
    sampler = CountingSampler()
    batcher = RequestBatcher(sampler, max_rows=12)               # three 4-row calls per pass at most

    async def main():
        return await asyncio.gather(*(batcher.sample(c) for c in calls))

    merged = asyncio.run(main())
    assert sampler.batch_schedules == [{(10, 1)}, {(10, 2)}, {(10, 1)}, {(10, 2)}]
    assert sampler.batch_sizes == [3, 3, 1, 1]
    assert batcher.stats()["forward_passes"] == 4 and batcher.stats()["samples"] == 32
    direct = LineSampler().sample_many(calls)
    assert all(np.array_equal(m, d) for m, d in zip(merged, direct))


def test_batcher_serves_the_search_reading_order_first_whatever_the_arrival_order():
    request = candidates_request([[0.0, 0.0]], (8.0, 0.0), (0.0, 1.0), 4)
    keys = [(r, t, c) for r in range(2) for t in range(3) for c in range(2)]          # round, tree, call
    results = []
    for order_seed in range(3):
        arrival = list(np.random.default_rng(order_seed).permutation(len(keys)))
        calls = [SampleCall(request, 100 + k, 10, priority=keys[k]) for k in arrival]
        sampler = CountingSampler()
        batcher = RequestBatcher(sampler, max_rows=8)                  # two 4-row calls per pass

        async def main():
            return await asyncio.gather(*(batcher.sample(c) for c in calls))

        got = asyncio.run(main())
        assert sampler.batch_keys == [sorted(keys)[i:i + 2] for i in range(0, len(keys), 2)]
        results.append({c.priority: g for c, g in zip(calls, got)})
    for k in keys:                                                      # each call's plans: its seed's
        assert np.array_equal(results[0][k], results[1][k]) and np.array_equal(results[0][k], results[2][k])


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


def test_batcher_cancel_drops_the_queued_calls_of_a_stopped_run():
    request = candidates_request([[0.0, 0.0]], (8.0, 0.0), (0.0, 1.0), 4)
    sampler = CountingSampler(delay=0.05)
    batcher = RequestBatcher(sampler, max_rows=4)

    async def main():
        first = asyncio.ensure_future(batcher.sample(SampleCall(request, 1, 10, run=5)))
        await asyncio.sleep(0.01)                                       # the first pass is running
        queued = [asyncio.ensure_future(batcher.sample(SampleCall(request, s, 10, run=r)))
                  for s, r in ((2, 5), (3, 5), (4, 6), (5, 0))]
        await asyncio.sleep(0)
        assert batcher.cancel(5) == 8                                   # two 4-row calls of run 5
        return await first, await asyncio.gather(*queued)

    first, (a, b, c, d) = asyncio.run(main())
    assert first is not None and a is None and b is None and c is not None and d is not None
    assert batcher.stats()["cancelled_calls"] == 2 and batcher.stats()["samples"] == 12


def test_model_server_merged_batch_matches_separate_calls(tiny_model):
    from cmctd.diffusion.model_server import ModelServer

    server = ModelServer(tiny_model)
    reqs = [candidates_request([[0.0, 0.0]], (8.0, 0.0), (0.0, 1.0), 3),
            candidates_request(np.array([[1.0, 0.0], [1.2, 0.1]]), (0.0, 8.0), (2.0,), 2, "position")]
    calls = [SampleCall(reqs[0], 1, 4), SampleCall(reqs[1], 2, 4), SampleCall(reqs[0], 3, 4, jump=2)]
    merged = server.sample_many(calls)
    assert server.stats.batches == 2                      # two schedules: (4, 1) merged, (4, 2) alone
    alone = [ModelServer(tiny_model).sample_many([c])[0] for c in calls]
    for m, a in zip(merged, alone):
        assert m.shape == a.shape and np.allclose(m, a, atol=1e-5)


def test_layers_cmctd_never_imports_ray_and_trees_never_import_torch():
    import subprocess
    import sys

    code = ("import sys, cmctd.planning.registry, cmctd.search.connectivity, cmctd.search.graph_file, cmctd.search.waypoints; "
            "assert 'ray' not in sys.modules, 'cmctd imported ray'; "
            "import cmctd.runtime.tree_worker, cmctd.runtime.graph_search, cmctd.runtime.preplan; "
            "assert 'ray' not in sys.modules, 'runtime logic imported ray'")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).returncode == 0
    tree_only = ("import sys, cmctd.runtime.tree_worker, cmctd.runtime.trees, cmctd.runtime.backend, "
                 "cmctd.runtime.batching, cmctd.cube.knowledge; assert 'torch' not in sys.modules and 'ray' not in sys.modules; "
                 # a tree actor imports the model-server actor's module too (to use its handle): a torch
                 # import there cost 1-2 s in each of 71 tree processes (start-up 124 s instead of 31 s)
                 "import cmctd.actors.tree_actor, cmctd.actors.model_server; assert 'torch' not in sys.modules")
    out = subprocess.run([sys.executable, "-c", tree_only], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
