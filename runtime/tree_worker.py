"""One search tree behind a call boundary: the plain class a Ray tree actor wraps.

A worker grows the tree of one `TreeJob` K iterations per `grow` call and reports the plans of the
nodes that call added. The job travels with every call, so a worker that was restarted (its state lost)
or reused for a new query rebuilds the tree from the job, replaying earlier rounds deterministically
from the job's seed; a report for round r is therefore the same whichever process computed it. Stops are
by run id: `stop(run_id)` ends that run's calls, also one that has not started yet, and no call resets it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from cmctd.search.knowledge import WorldKnowledge
from cmctd.diffusion.sampler import Sampler
from cmctd.search.tree import SearchSpec, SearchTree


@dataclass(frozen=True)
class TreeJob:
    """What a tree searches: what its planner knows of the world, its origin, the spec, the seed of its
    rng. `search` names the query the tree belongs to (a new search rebuilds the tree)."""

    search: str
    knowledge: WorldKnowledge
    origin: tuple[float, float]
    spec: SearchSpec
    seed: int


@dataclass(frozen=True)
class SearchStats:
    """A tree's counters so far (addable: a search's totals are the sum over its trees). `samples`: rows
    the tree sent to the denoiser, one per candidate plan (the model server counts the same unit)."""

    expansions: int = 0
    sampler_calls: int = 0
    samples: int = 0
    nodes: int = 0

    def __add__(self, other: "SearchStats") -> "SearchStats":
        return SearchStats(self.expansions + other.expansions, self.sampler_calls + other.sampler_calls,
                           self.samples + other.samples, self.nodes + other.nodes)


@dataclass(frozen=True)
class TreeReport:
    """What one `grow` call sends back: the full plans (from the tree's origin) of the nodes it added."""

    tree: int
    round: int
    plans: list[np.ndarray]
    done: bool
    stopped: bool = False
    expansions: int = 0
    dead: bool = False
    stats: SearchStats | None = None      # the tree's totals after this call (None: it did not run)


class Stopped(Exception):
    """Raised inside a tree iteration when its run was stopped (the iteration is abandoned)."""


class _TreeSampler:
    """The worker's sampler for one `grow` call: stamps every call with its canonical priority (round,
    tree, call number) and run id, so the model server serves the work the search reads next first and
    can drop a stopped run's queue; checks for a stop before every call, and takes a dropped call as
    one, so a stop cuts an iteration short instead of waiting for its remaining denoiser calls."""

    def __init__(self, sampler: Sampler, stopped, round_: int, index: int, run_id: int):
        self.sampler, self.stopped = sampler, stopped
        self.round, self.index, self.run_id, self.count = round_, index, run_id, 0
        self.horizon, self.frame_stack = sampler.horizon, sampler.frame_stack

    def sample_many(self, calls):
        if self.stopped():
            raise Stopped
        stamped = []
        for call in calls:
            stamped.append(replace(call, priority=(self.round, self.index, self.count), run=self.run_id))
            self.count += 1
        plans = self.sampler.sample_many(stamped)
        if any(p is None for p in plans):
            raise Stopped
        return plans


class TreeWorker:
    def __init__(self, sampler: Sampler):
        self.sampler = sampler
        self.stopped_run = -1
        self._knowledge: dict[str, WorldKnowledge] = {}    # by key: keeps its cached distance fields
        self._key: tuple | None = None
        self.tree: SearchTree | None = None
        self.rng: np.random.Generator | None = None
        self.rounds_done = 0

    def stop(self, run_id: int) -> None:
        """Stop every call of run `run_id` (and of earlier runs), including one not started yet."""
        self.stopped_run = max(self.stopped_run, run_id)

    def grow(self, index: int, job: TreeJob, round_: int, iterations: int, run_id: int) -> TreeReport:
        """Round `round_` of tree `index`: `iterations` more iterations (after replaying any rounds this
        process has not seen), unless the run is stopped or the tree is done."""
        stopped = lambda: self.stopped_run >= run_id  # noqa: E731
        if stopped():
            return TreeReport(index, round_, [], done=False, stopped=True)
        key = (job.search, job.seed, index)
        if key != self._key or self.rounds_done > round_:
            self._build(job)
            self._key = key
        sampler = _TreeSampler(self.sampler, stopped, round_, index, run_id)
        tree = self.tree
        before, k0 = len(tree.nodes), tree.expansions      # (a stop mid-replay: the run is over anyway)
        try:
            while self.rounds_done < round_:                    # catch up after a restart
                tree.grow(sampler, self.rng, iterations)
                self.rounds_done += 1
            before, k0 = len(tree.nodes), tree.expansions
            tree.grow(sampler, self.rng, iterations, should_stop=stopped)
            self.rounds_done += 1
        except Stopped:               # a stop, or a call the server dropped because the run was stopped
            self.stop(run_id)
        if stopped():             # a cut round (or iteration) leaves the tree off its schedule: rebuild next time
            self._key = None
        plans = [tree.plan(i) for i in range(before, len(tree.nodes))]
        return TreeReport(index, round_, plans, done=tree.done, stopped=stopped(),
                          expansions=tree.expansions - k0,
                          stats=SearchStats(tree.expansions, tree.sampler_calls, tree.samples, len(tree.nodes)))

    def _build(self, job: TreeJob) -> None:
        knowledge = self._knowledge.setdefault(job.knowledge.key, job.knowledge)
        self.tree = SearchTree(knowledge, job.origin, job.spec)
        self.rng = np.random.default_rng(job.seed)
        self.rounds_done = 0
