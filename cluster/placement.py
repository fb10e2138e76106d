"""Where the actors go, decided from the cluster's resources.

- Model servers: one replica per GPU (`num_gpus=1` each) where the cluster has GPUs, else one CPU
  replica (`num_cpus=1`); trees are spread over the replicas round-robin.
- Nodes can be dedicated with custom resources: a node started with `--resources '{"cmctd_model": 1}'`
  gets the model servers, `cmctd_coordinator` the coordinator, `cmctd_tree` the trees. Without them,
  Ray places freely.
- Trees and the coordinator reserve no CPU (they mostly wait on the server), so 71 trees fit a laptop.
- Fault tolerance: servers restart without limit and their calls are retried (a killed server's
  pending requests complete on the new one); trees restart and their `grow` is retried (the worker
  replays its rounds from the job's seed); the coordinator restarts once.
"""

from __future__ import annotations

from dataclasses import dataclass

MODEL, COORDINATOR, TREE = "cmctd_model", "cmctd_coordinator", "cmctd_tree"
TREE_RESTARTS = 3


@dataclass(frozen=True)
class Placement:
    servers: list[dict]
    coordinator: dict
    tree: dict


def _pin(options: dict, resources: dict, name: str) -> dict:
    if resources.get(name, 0) > 0:
        options = {**options, "resources": {name: 0.001}}
    return options


def plan_placement(resources: dict) -> Placement:
    """Actor options for a cluster with `resources` (`ray.cluster_resources()`)."""
    gpus = int(resources.get("GPU", 0))
    server = {"num_cpus": 1, "max_restarts": -1, "max_task_retries": -1}
    if gpus:
        server["num_gpus"] = 1
    servers = [_pin(server, resources, MODEL)] * max(1, gpus)
    coordinator = _pin({"num_cpus": 0, "max_restarts": 1, "max_task_retries": 1}, resources, COORDINATOR)
    tree = _pin({"num_cpus": 0, "max_restarts": TREE_RESTARTS, "max_task_retries": -1}, resources, TREE)
    return Placement(servers, coordinator, tree)
