"""The Ray back end on an embedded single-node Ray: same plan as in-process, stops, restarts."""

import os
import signal
import time
from functools import partial

import numpy as np
import pytest

from tests import line_sampler
from tests.line_sampler import LineSampler
from tests.runtime.test_distributed import s_job

from cmctd.runtime.backend import LocalBackend
from cmctd.runtime.graph_search import run_search
from cmctd.runtime.trees import LocalTrees

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def local_ray():
    from ray import cloudpickle

    cloudpickle.register_pickle_by_value(line_sampler)     # workers cannot import the tests folder
    ray.init(address="local", num_cpus=2, include_dashboard=False, object_store_memory=100 * 2**20,
             log_to_driver=False, logging_level="ERROR")
    yield
    ray.shutdown()


def actors(trees: int, delay: float = 0.0, coordinator: bool = True):
    from cmctd.cluster.composers import ray_backend

    backend = ray_backend(partial(LineSampler, delay), trees, coordinator=coordinator)
    backend.prepare()
    return backend


def test_ray_back_end_finds_the_in_process_plan(local_ray):
    job = s_job(seed=1)
    local = run_search(job, LocalTrees(LineSampler()), run_id=1)
    a = actors(len(job.trees))
    try:
        remote = a.search(job)
        stats = a.stats()[0]
    finally:
        a.close()
    assert local.success and remote.success
    assert np.array_equal(local.plan, remote.plan) and local.edges == remote.edges
    assert local.expansions == remote.expansions
    assert stats["calls"] > 0 and stats["max_batch"] >= 12


def test_stop_reaches_running_and_not_yet_started_tree_calls(local_ray):
    a = actors(1, delay=0.05)
    tree = a.trees[0]
    job = s_job(seed=0, iterations=10_000).trees[0]
    try:
        running = tree.grow.remote(0, job, 0, 10_000, 7)
        queued = tree.grow.remote(0, job, 1, 10_000, 7)          # waits behind the running call
        time.sleep(1.0)
        t0 = time.perf_counter()
        ray.get(tree.stop.remote(7))
        first, second = ray.get([running, queued], timeout=20)
        assert time.perf_counter() - t0 < 5
        assert first.stopped and first.expansions < 1000 and second.stopped and second.expansions == 0
        ray.get(tree.stop.remote(8))                              # a stop that arrives before the run
        assert ray.get(tree.grow.remote(0, job, 0, 10, 8)).stopped
        assert not ray.get(tree.grow.remote(0, job, 0, 1, 9)).stopped   # a later run is not affected
    finally:
        a.close()


def test_coordinator_stop_ends_a_search_in_flight(local_ray):
    job = s_job(seed=1, iterations=10_000, full_horizon=10)      # can never fit: would run for hours
    a = actors(len(job.trees), delay=0.02)
    try:
        ref = a.coordinator.search.remote(job)
        time.sleep(2.0)
        t0 = time.perf_counter()
        a.coordinator.stop.remote()
        result = ray.get(ref, timeout=30)
        assert result.reason == "stopped" and time.perf_counter() - t0 < 10
    finally:
        a.close()


def test_killed_tree_actor_and_model_server_still_give_the_plan(local_ray):
    job = s_job(seed=1)
    local = run_search(job, LocalTrees(LineSampler()), run_id=1)
    a = actors(len(job.trees), delay=0.01)
    try:
        tree_pid = ray.get(a.trees[0].where.remote())["pid"]
        server_pid = ray.get(a.servers[0].info.remote())["pid"]
        ref = a.coordinator.search.remote(job)
        time.sleep(1.0)
        assert not ray.wait([ref], timeout=0)[0]                       # mid-run
        os.kill(tree_pid, signal.SIGKILL)
        time.sleep(0.5)
        assert not ray.wait([ref], timeout=0)[0]
        os.kill(server_pid, signal.SIGKILL)
        result = ray.get(ref, timeout=120)
        assert ray.get(a.trees[0].where.remote())["pid"] != tree_pid        # it was restarted
        assert ray.get(a.servers[0].info.remote())["pid"] != server_pid
    finally:
        a.close()
    # the restarted tree replayed its rounds from the job's seed: the plan is the undisturbed one
    assert result.success and result.dead_trees == 0
    assert np.array_equal(result.plan, local.plan)


def test_graph_build_on_tree_actors_matches_the_in_process_build(local_ray, tmp_path):
    from tests.runtime.test_preplan import HORIZON, SETTINGS, SPEC, WAYPOINTS

    from cmctd.runtime.preplan import build_graph
    from tests.runtime.test_distributed import KNOWLEDGE

    local = build_graph(KNOWLEDGE, WAYPOINTS, SPEC, HORIZON, SETTINGS, LocalBackend(LineSampler()),
                        tmp_path / "local.msgpack", "h")
    a = actors(3, coordinator=False)               # fewer actors than pairs: each takes the next free pair
    assert a.coordinator is None   # a build drives its trees from the driver
    try:
        remote = build_graph(KNOWLEDGE, WAYPOINTS, SPEC, HORIZON, SETTINGS, a,
                             tmp_path / "ray.msgpack", "h")
    finally:
        a.close()
    assert remote.complete and set(remote.done) == set(local.done)
    assert remote.edges() == local.edges()
