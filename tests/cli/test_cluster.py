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

import pytest

from tests import line_sampler
from tests.line_sampler import LineSampler
from tests.runtime.test_distributed import s_job

from cmctd.cluster.cli import main

ray = pytest.importorskip("ray")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_three_node_cluster_places_server_coordinator_and_trees_by_custom_resource():
    from ray import cloudpickle
    from ray.cluster_utils import Cluster

    from cmctd.cluster.composers import ray_backend

    cloudpickle.register_pickle_by_value(line_sampler)
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "resources": {"cmctd_model": 1}})
    coord_node = cluster.add_node(num_cpus=1, resources={"cmctd_coordinator": 1})
    tree_node = cluster.add_node(num_cpus=1, resources={"cmctd_tree": 1})
    try:
        ray.init(address=cluster.address, log_to_driver=False, logging_level="ERROR")
        job = s_job(seed=1)
        a = ray_backend(partial(LineSampler), len(job.trees))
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


RAY_BIN = Path(sys.executable).with_name("ray")
CLI = Path(sys.executable).with_name("cmctd-cluster")


def start_head(port: int, env: dict) -> subprocess.Popen:
    """A `ray start --head --block` of this test's own, ended by its process group (never `ray stop`)."""
    head = subprocess.Popen([str(RAY_BIN), "start", "--head", f"--port={port}", "--num-cpus=2",
                             "--disable-usage-stats", "--include-dashboard=false", "--block"],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 60
    while time.time() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            time.sleep(0.5)
    time.sleep(2.0)
    return head


def test_plan_connects_to_a_ray_start_head(tmp_path):
    if not RAY_BIN.exists() or not CLI.exists():
        pytest.skip("needs the installed `ray` and `cmctd-cluster` scripts")
    port = free_port()
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    env.pop("RAY_ADDRESS", None)
    head = start_head(port, env)
    try:
        out = subprocess.run([str(CLI), "plan", "--maze", "medium", "--start-cell", "2,1", "--goal-cell", "2,2",
                              "--composer", "distributed", "--address", f"127.0.0.1:{port}",
                              "--tree-iterations", "2", "--samples", "8", "--out", str(tmp_path)],
                             env=env, capture_output=True, text=True, timeout=240)
        assert out.returncode == 0, out.stderr[-2000:]
        assert f"Ray cluster at 127.0.0.1:{port}" in out.stdout
        assert "SUCCESS" in out.stdout and "model server 0:" in out.stdout and "forward passes" in out.stdout
        assert not out.stderr.strip(), out.stderr[-2000:]       # Ray's own messages went to the log file
        assert "(raylet)" not in out.stdout and "WARNING" not in out.stdout
        record = next(tmp_path.glob("*.json"))
        assert record.stat().st_size > 0 and any(tmp_path.glob("*.png"))
    finally:
        os.killpg(head.pid, signal.SIGTERM)                  # only the processes this test started


#: A client that tries to attach to a cluster and use it; prints what happened.
CLIENT = """
import sys, ray
try:
    ray.init(address=sys.argv[1], log_to_driver=False, logging_level="ERROR")
except Exception as e:
    print("refused", type(e).__name__)
    sys.exit(0)
print("nodes", len(ray.nodes()))
print("ran", ray.get(ray.remote(lambda: 42).remote()))
"""


def client(address: str, env: dict) -> str:
    out = subprocess.run([sys.executable, "-c", CLIENT, address], env=env, capture_output=True, text=True,
                         timeout=120)
    return out.stdout.strip()


def test_clusters_refuse_clients_without_the_token(tmp_path):
    """Token authentication keeps others out of a `ray start --head` cluster and of the embedded one a
    default command starts: no token, or a wrong one, is refused before it can read or submit anything."""
    if not RAY_BIN.exists():
        pytest.skip("needs the installed `ray` script")
    from cmctd.cluster.connection import TOKEN_FILE

    port = free_port()
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    for var in ("RAY_ADDRESS", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH"):
        env.pop(var, None)
    wrong = {**env, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": "0" * 64}
    none = {**env, "HOME": str(tmp_path)}                  # no ~/.ray/auth_token, no auth mode
    none.pop("RAY_AUTH_MODE", None)
    right = {**env, "RAY_AUTH_MODE": "token"}
    head = start_head(port, env)
    try:
        assert TOKEN_FILE.is_file() and TOKEN_FILE.stat().st_mode & 0o077 == 0     # the token: owner only
        address = f"127.0.0.1:{port}"
        assert client(address, wrong).startswith("refused")
        assert client(address, none).startswith("refused")
        assert client(address, right).splitlines()[-1] == "ran 42"     # the test can fail: the token works
    finally:
        os.killpg(head.pid, signal.SIGTERM)
    # the embedded Ray of a default command (`cmctd.cluster.connection.connect()` with no address)
    embedded = subprocess.Popen(
        [sys.executable, "-c", "import sys, time, ray; from cmctd.cluster.connection import connect; connect(); "
         "print(ray.get_runtime_context().gcs_address, flush=True); time.sleep(120)"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, start_new_session=True)
    try:
        address = embedded.stdout.readline().strip()
        assert ":" in address
        assert client(address, wrong).startswith("refused")
        assert client(address, none).startswith("refused")
        assert client(address, right).splitlines()[-1] == "ran 42"
    finally:
        os.killpg(embedded.pid, signal.SIGTERM)


def test_sigterm_ends_a_command_connected_to_ray_as_ctrl_c_does():
    """`ray.init` puts its own crash handler on SIGTERM (a stack dump, then death, so a scheduler's stop
    skipped the command's shutdown); after `connect` the command's handler is back: SIGTERM raises
    KeyboardInterrupt, as Ctrl-C does, and the command ends cleanly."""
    code = ("import os, signal, time\n"
            "from cmctd.cluster.cli import _terminate\n"
            "from cmctd.cluster.connection import connect, disconnect\n"
            "signal.signal(signal.SIGTERM, _terminate)\n"
            "connect(num_cpus=1)\n"
            "try:\n"
            "    os.kill(os.getpid(), signal.SIGTERM)\n"
            "    time.sleep(60)\n"
            "except KeyboardInterrupt:\n"
            "    print('interrupted', flush=True)\n"
            "finally:\n"
            "    disconnect()\n")
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    env.pop("RAY_ADDRESS", None)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=180)
    assert out.returncode == 0 and out.stdout.strip().splitlines()[-1] == "interrupted", out.stderr[-2000:]
    assert "SIGTERM received" not in out.stderr
