"""What `eval` and `plan` drive: a planner, with the defaults every planner shares.

A planner has a `name`, what it knows of the world (`knowledge`; None only for the scripted oracle,
which reads the env map) and `solve(episode, rng) -> dict`, which drives the episode (open loop: plan,
then `episode.follow` once; closed loop: plan and follow repeatedly) and returns its own statistics.
`prepare` starts what it runs on before the first query is timed and `close` removes it (both nothing
for the in-process planners; the graph composers start and remove their back end);
`runtime_summary` says where it ran.
"""

from __future__ import annotations

import numpy as np

from cmctd.execution import Episode
from cmctd.knowledge import Knowledge


class Planner:
    name: str = "planner"
    knowledge: Knowledge | None = None

    def solve(self, episode: Episode, rng: np.random.Generator) -> dict:
        raise NotImplementedError

    def prepare(self) -> None:
        """Start what the planner runs on (nothing to start by default)."""

    def close(self) -> None:
        """Remove what `prepare` started (nothing by default)."""

    def runtime_summary(self) -> dict:
        """Where the planner ran and its model servers' statistics (nothing to say by default)."""
        return {}
