"""What `eval` and `plan` drive: a planner, with the defaults every planner shares.

A planner has a `name`, what it knows of the world (`knowledge`; None only for the scripted oracle,
which reads the env map) and `solve(episode, rng) -> Solution`, which drives the episode (open loop:
plan, then `episode.follow` once; closed loop: plan and follow repeatedly) and returns its own
statistics and the trace of its search (what pictures draw; nothing reads it to plan).
`prepare` starts what it runs on before the first query is timed and `close` removes it (both nothing
for the in-process planners; the graph composers start and remove their back end);
`runtime_summary` says where it ran.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cmctd.planning.episode import Episode
from cmctd.search.knowledge import WorldKnowledge


@dataclass(frozen=True)
class SearchTrace:
    """What a search explored: its plans, and a graph composer's nodes [N, 2] and edges as point pairs."""

    plans: tuple[np.ndarray, ...] = ()
    nodes: np.ndarray | None = None
    edges: tuple[tuple[np.ndarray, np.ndarray], ...] = ()


@dataclass(frozen=True)
class Solution:
    """What `Planner.solve` returns: the planner's statistics (recorded in results.json) and its trace."""

    stats: dict = field(default_factory=dict)
    trace: SearchTrace = SearchTrace()


class Planner:
    name: str = "planner"
    knowledge: WorldKnowledge | None = None

    def solve(self, episode: Episode, rng: np.random.Generator) -> Solution:
        raise NotImplementedError

    def prepare(self) -> None:
        """Start what the planner runs on (nothing to start by default)."""

    def close(self) -> None:
        """Remove what `prepare` started (nothing by default)."""

    def runtime_summary(self) -> dict:
        """Where the planner ran and its model servers' statistics (nothing to say by default)."""
        return {}
