"""Planner registry: the names `cmctd-cluster eval --planner` accepts.

A planner is any object with a `name` and `solve(episode, rng) -> dict` that drives the episode
(open loop: plan, then `episode.follow` once; closed loop: plan and follow repeatedly) and returns its
own statistics.
"""

from __future__ import annotations

from typing import Callable, Protocol

import numpy as np

from cmctd.errors import UserError
from cmctd.execution import Episode
from cmctd.oracle import OraclePlanner


class Planner(Protocol):
    name: str

    def solve(self, episode: Episode, rng: np.random.Generator) -> dict: ...


PLANNERS: dict[str, Callable[..., Planner]] = {
    "oracle": lambda **_: OraclePlanner(),
}


def make_planner(name: str, **options) -> Planner:
    """Build planner `name`; `options` are the CLI's planner settings (each planner takes what it needs)."""
    if name not in PLANNERS:
        raise UserError(f"unknown planner {name!r}; choose one of: {', '.join(PLANNERS)}")
    return PLANNERS[name](**options)
