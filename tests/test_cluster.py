"""Placement on a simulated 3-node cluster, and the CLI against a real `ray start --head` and a dead
address."""

import os
import signal
import socket
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import line_sampler
import pytest
from line_sampler import LineSampler
from test_distributed import s_job

from cmctd.cluster.cli import main

ray = pytest.importorskip("ray")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_three_node_cluster_places_server_coordinator_and_trees_by_custom_resource():
    from ray import cloudpickle
    from ray.cluster_utils import Cluster

    from cmctd.cluster.ray_backend import RayBackend

    cloudpickle.register_pickle_by_value(line_sampler)
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "resources": {"cmctd_model": 1}})
    coord_node = cluster.add_node(num_cpus=1, resources={"cmctd_coordinator": 1})
    tree_node = cluster.add_node(num_cpus=1, resources={"cmctd_tree": 1})
    try:
        ray.init(address=cluster.address, log_to_driver=False, logging_level="ERROR")
        job = s_job(seed=1)
        a = RayBackend(partial(LineSampler), len(job.trees))
        try:
            a.prepare()
            nodes = {"server": ray.get(a.servers[0].info.remote())["node"],
                     "coordinator": ray.get(a.coordinator.where.remote())["node"],
                     "trees": {ray.get(t.where.remote())["node"] for t in a.trees}}
            result = a.search(job)
        finally:
            a.close()
        assert nodes["server"] == cluster.head_node.node_id
        assert nodes["coordinator"] == coord_node.node_id
        assert nodes["trees"] == {tree_node.node_id}
        assert result.success
    finally:
        ray.shutdown()
        cluster.shutdown()


def test_dead_address_is_one_clear_line_fast(capsys):
    port = free_port()                                        # nothing listens there
    t0 = time.perf_counter()
    code = main(["plan", "--maze", "medium", "--task", "1", "--address", f"127.0.0.1:{port}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: no Ray cluster answers at 127.0.0.1:")
    assert "ray start --head" in err[0]
    assert time.perf_counter() - t0 < 10


def test_plan_connects_to_a_ray_start_head(tmp_path):
    ray_bin = Path(sys.executable).with_name("ray")
    cli = Path(sys.executable).with_name("cmctd-cluster")
    if not ray_bin.exists() or not cli.exists():
        pytest.skip("needs the installed `ray` and `cmctd-cluster` scripts")
    port = free_port()
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    env.pop("RAY_ADDRESS", None)
    head = subprocess.Popen([str(ray_bin), "start", "--head", f"--port={port}", "--num-cpus=2",
                             "--disable-usage-stats", "--include-dashboard=false", "--block"],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.time() + 60
        while time.time() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.5)
        time.sleep(2.0)
        out = subprocess.run([str(cli), "plan", "--maze", "medium", "--start-cell", "2,1", "--goal-cell", "2,2",
                              "--composer", "distributed", "--address", f"127.0.0.1:{port}",
                              "--tree-iterations", "2", "--samples", "8", "--out", str(tmp_path)],
                             env=env, capture_output=True, text=True, timeout=240)
        assert out.returncode == 0, out.stderr[-2000:]
        assert f"Ray cluster at 127.0.0.1:{port}" in out.stdout
        assert "SUCCESS" in out.stdout and "model_servers" in out.stdout
        record = next(tmp_path.glob("*.json"))
        assert record.stat().st_size > 0 and any(tmp_path.glob("*.png"))
    finally:
        os.killpg(head.pid, signal.SIGTERM)                  # only the processes this test started
        try:
            head.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
