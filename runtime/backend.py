"""The execution seam: where a composer's searches run, behind one interface.

A `Backend` runs a graph search (`search`: the Distributed Composer's query, a Preplan query) or a
batch of independent tree jobs (`run_jobs`: the Preplan graph build's waypoint pairs), owns whatever
it runs them on (`prepare` starts it before the first query is timed, `close` removes it), says where
that is (`description`) and reports its model servers' statistics (`stats`). `LocalBackend` runs
everything in this process; the Ray back end (`cmctd.actors.ray_backend.RayBackend`) runs every tree in a
Ray actor, the searches in a coordinator actor and the denoising in a model-server actor. Both run the
same `cmctd.runtime.graph_search.run_search` over a tree pool (`cmctd.runtime.trees`), so the same seed gives the
same plan on either.
"""

from __future__ import annotations

from typing import Iterator, Protocol

from cmctd.diffusion.sampler import Sampler
from cmctd.runtime.graph_search import GraphSearchJob, SearchOutcome, run_search
from cmctd.runtime.tree_worker import TreeJob, TreeReport
from cmctd.runtime.trees import LocalTrees


class Backend(Protocol):
    description: str

    def prepare(self) -> None: ...

    def search(self, job: GraphSearchJob) -> SearchOutcome: ...

    def run_jobs(self, jobs: list[TreeJob], iterations: int) -> Iterator[TreeReport]: ...

    def stats(self) -> list[dict]: ...

    def close(self) -> None: ...


class LocalBackend:
    """Every tree in this process, sharing one sampler (a `ModelServer` batches each tree's calls): the
    baseline, the unit-test back end and the determinism reference."""

    description = "in-process"

    def __init__(self, sampler: Sampler):
        self.sampler = sampler
        self.trees = LocalTrees(sampler)
        self.run_id = 0

    def prepare(self) -> None:
        """Nothing to start."""

    def search(self, job: GraphSearchJob) -> SearchOutcome:
        self.run_id += 1
        return run_search(job, self.trees, self.run_id)

    def run_jobs(self, jobs: list[TreeJob], iterations: int) -> Iterator[TreeReport]:
        self.run_id += 1
        return self.trees.run_jobs(jobs, iterations, self.run_id)

    def stats(self) -> list[dict]:
        """The model server's counters (none for another sampler, e.g. a test's)."""
        from cmctd.diffusion.model_server import ModelServer      # torch: only where statistics are asked for

        return [self.sampler.stats.to_dict()] if isinstance(self.sampler, ModelServer) else []

    def close(self) -> None:
        self.trees.stop(self.run_id)
