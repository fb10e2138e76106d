"""Benchmark of the model-server actor: batched sampling throughput through Ray vs in-process.

    python benchmarks/model_server.py [--maze medium] [--trees 1,4,16] [--seconds 8] [--repeats 3]
                                      [--knowledge data|paper|map]

For each concurrency T, T client actors play tree actors: each keeps `--in-flight` (default 2) whole
sampling calls outstanding at the model-server actor (a tree expansion's call: 50 candidates over the
guidance set, 10 DDIM steps), so the server merges up to 2T calls per forward pass. Measured: samples/s
over the window (first call sent to last returned), and the server's batch sizes. The in-process
baseline runs `ModelServer.sample_many` on batches of the same composition (the server's mean number
of calls per batch) in this process, with the same one torch thread. Ray and in-process runs alternate,
`--repeats` times each; the table reports medians and their ratio. A third column runs the same
in-process loop inside a Ray worker process (an actor holding its own `ModelServer`, no calls through
Ray): the part of the gap that is the worker process itself rather than the server's queue and transport. `--knowledge` sets the speed limit
the calls' plans are projected onto (data and map: 0.2; paper: none). Writes JSON to --out.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from functools import partial
from pathlib import Path

import numpy as np
import ray

from cmctd.pointmaze.family import guidance_set
from cmctd.pointmaze.knowledge_file import load_knowledge
from cmctd.diffusion.request import DEFAULT_STEPS, candidates_request
from cmctd.diffusion.sampler import SampleCall
from cmctd.pointmaze.world import load_world

SAMPLES = 50


def expansion_call(world, seed: int, limit: float | None) -> SampleCall:
    """A tree expansion's call between random free cells (the benchmark's workload, drawn from the map)."""
    rng = np.random.default_rng(seed)
    free = world.geometry.free_cells
    start = world.geometry.ij_to_xy(free[rng.integers(len(free))])
    goal = world.geometry.ij_to_xy(free[rng.integers(len(free))])
    request = candidates_request([start], goal, guidance_set(world.name), SAMPLES, limit=limit)
    return SampleCall(request, seed, DEFAULT_STEPS)


@ray.remote(num_cpus=0)
class Client:
    """A stand-in for a tree actor: `in_flight` calls outstanding, until `seconds` have passed."""

    def __init__(self, server, calls):
        self.server = server
        self.calls = calls

    def run(self, seconds: float, in_flight: int) -> dict:
        t0 = time.perf_counter()
        pending, done, k = [], 0, 0
        while True:
            while len(pending) < in_flight and time.perf_counter() - t0 < seconds:
                pending.append(self.server.sample.remote(self.calls[k % len(self.calls)]))
                k += 1
            if not pending:
                break
            ready, pending = ray.wait(pending, num_returns=1)
            done += len(ray.get(ready)[0])
        return {"samples": done, "start": t0, "end": time.perf_counter()}


@ray.remote(num_cpus=1)
class InWorker:
    """The in-process baseline run inside a Ray worker process (its own server; no Ray calls)."""

    def __init__(self, factory, calls):
        import torch

        torch.set_num_threads(1)
        self.server = factory()
        self.calls = calls

    def run(self, calls_per_batch: int, seconds: float) -> dict:
        return inprocess_run(self.server, self.calls, calls_per_batch, seconds)


def ray_run(server, clients, seconds: float, in_flight: int) -> dict:
    ray.get(server.reset_stats.remote())
    t0 = time.perf_counter()
    outs = ray.get([c.run.remote(seconds, in_flight) for c in clients])
    wall = time.perf_counter() - t0
    stats = ray.get(server.stats.remote())
    samples = sum(o["samples"] for o in outs)
    return {"samples": samples, "seconds": wall, "samples_per_s": samples / wall, "server": stats}


def inprocess_run(server, calls, calls_per_batch: int, seconds: float) -> dict:
    t0 = time.perf_counter()
    samples, k = 0, 0
    while time.perf_counter() - t0 < seconds:
        batch = [calls[(k + i) % len(calls)] for i in range(calls_per_batch)]
        k += calls_per_batch
        samples += sum(len(p) for p in server.sample_many(batch))
    wall = time.perf_counter() - t0
    return {"samples": samples, "seconds": wall, "samples_per_s": samples / wall}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--maze", default="medium")
    p.add_argument("--trees", default="1,4,16")
    p.add_argument("--in-flight", type=int, default=2)
    p.add_argument("--seconds", type=float, default=15.0)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--knowledge", default="data", help="data (default), paper or map (privileged)")
    p.add_argument("--out", type=Path, default=Path("runs/bench/model_server.json"))
    args = p.parse_args()

    import torch

    from cmctd.actors.model_server import ModelServerActor
    from cmctd.diffusion.model_server import load_server

    torch.set_num_threads(1)
    world = load_world(args.maze)
    limit = load_knowledge(world, args.knowledge).step_limit
    calls = [expansion_call(world, s, limit) for s in range(64)]
    local = load_server(args.maze)
    ray.init(address="local", num_cpus=2, include_dashboard=False, object_store_memory=200 * 2**20,
             log_to_driver=False, logging_level="ERROR")
    server = ModelServerActor.options(num_cpus=1).remote(partial(load_server, args.maze), 1)
    ray.get(server.info.remote())
    in_worker = InWorker.remote(partial(load_server, args.maze), calls)
    rows = []
    for t in [int(x) for x in args.trees.split(",")]:
        clients = [Client.remote(server, calls[i::t] or calls) for i in range(t)]
        ray.get([c.run.remote(0.5, 1) for c in clients])          # warm-up: actors up, first batches
        ray_runs, local_runs, worker_runs = [], [], []
        for _ in range(args.repeats):
            r = ray_run(server, clients, args.seconds, args.in_flight)
            ray_runs.append(r)
            per_batch = max(1, round(r["server"]["mean_batch"] / SAMPLES))
            local_runs.append(inprocess_run(local, calls, per_batch, args.seconds))
            worker_runs.append(ray.get(in_worker.run.remote(per_batch, args.seconds)))
        rs = statistics.median(r["samples_per_s"] for r in ray_runs)
        ls = statistics.median(r["samples_per_s"] for r in local_runs)
        ws = statistics.median(r["samples_per_s"] for r in worker_runs)
        row = {"trees": t, "in_flight": args.in_flight, "ray_samples_per_s": round(rs, 1),
               "inprocess_samples_per_s": round(ls, 1), "ratio": round(rs / ls, 3),
               "in_worker_samples_per_s": round(ws, 1), "in_worker_ratio": round(ws / ls, 3),
               "mean_batch_rows": statistics.median(r["server"]["mean_batch"] for r in ray_runs),
               "mean_wait_ms": statistics.median(r["server"]["mean_wait_ms"] for r in ray_runs),
               "ray_runs": ray_runs, "inprocess_runs": local_runs, "in_worker_runs": worker_runs}
        rows.append(row)
        print(json.dumps({k: v for k, v in row.items() if not k.endswith("_runs")}), flush=True)
        for c in clients:
            ray.kill(c)
    ray.shutdown()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"maze": args.maze, "knowledge": args.knowledge, "seconds": args.seconds, "repeats": args.repeats,
                                    "rows": rows}, indent=1))
    print(f"\n{'trees':>5} {'batch rows':>10} {'Ray samples/s':>13} {'in-process':>10} {'ratio':>6} "
          f"{'in a worker':>11} {'ratio':>6}")
    for r in rows:
        print(f"{r['trees']:>5} {r['mean_batch_rows']:>10.0f} {r['ray_samples_per_s']:>13.1f} "
              f"{r['inprocess_samples_per_s']:>10.1f} {r['ratio']:>6.3f} {r['in_worker_samples_per_s']:>11.1f} "
              f"{r['in_worker_ratio']:>6.3f}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
