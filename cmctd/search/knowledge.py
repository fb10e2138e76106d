"""What a planner knows of its world, as the search and the runtime ask it: the protocol every family's
knowledge answers (PointMaze's `cmctd.pointmaze.knowledge.Knowledge`, `cmctd.cube.knowledge.CubeKnowledge`,
`cmctd.visual.knowledge.VisualKnowledge`).

The setting is offline goal-conditioned RL: a planner learns the world from its dataset and nothing else,
so everything shared code asks about the world goes through this seam, never through the env.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np

from cmctd.errors import UserError

if TYPE_CHECKING:
    from cmctd.search.objective import Objective

#: What a planner may know (`--knowledge`): `data` (default; learned from the dataset alone), `paper` (the
#: paper's agent), `map` (the env's map: privileged, an ablation only, labelled wherever it is printed),
#: `paper-map` (the paper's agent with the env map's wall test: privileged, the ceiling of a model that has
#: learned the walls exactly).
MODES = ("data", "paper", "map", "paper-map")
DEFAULT_MODE = "data"
PRIVILEGED = "privileged: uses the env map"
LABELS = {
    "data": "data: free space and speed learned from the dataset",
    "paper": "paper: warp-only reward, straight-line progress, raw plans",
    "map": f"map ({PRIVILEGED})",
    "paper-map": f"paper-map: the paper's agent, walls from the env map ({PRIVILEGED})",
}


def mode_label(mode: str) -> str:
    """How results print a knowledge mode ('oracle': the scripted oracle, which reads the env map)."""
    return LABELS.get(mode, f"{mode} ({PRIVILEGED})")


def check_mode(mode: str) -> str:
    if mode not in MODES:
        raise UserError(f"unknown knowledge mode {mode!r}; choose one of: {', '.join(MODES)}")
    return mode


#: The search's default arrival radius, in the units of a plan's first two numbers (PointMaze's world
#: units; OGBench's PointMaze success radius is the same 1.0).
GOAL_TOLERANCE = 1.0


class WorldKnowledge(Protocol):
    #: the world's name (as its files record it); mode: one of MODES ('map', 'paper-map': privileged)
    world_name: str
    mode: str
    #: a content hash (workers cache derived tables by it; graph files record it)
    key: str

    @property
    def label(self) -> str:
        """How results print this knowledge."""
        ...

    @property
    def privileged(self) -> bool:
        """Whether it reads the env (an ablation only)."""
        ...

    @property
    def paper_agent(self) -> bool:
        """Whether this is the paper's agent ('paper', 'paper-map'): its Preplan queries link to every
        waypoint and its graph builds every pair, as the paper's do."""
        ...

    @property
    def step_limit(self) -> float | None:
        """The per-axis increment bound sampling projects plans onto (None: no projection)."""
        ...

    def describe(self) -> dict:
        """What results files record about it."""
        ...

    def objective(self, spec) -> "Objective":
        """What a search tree with `spec` searches toward (a new one per search: what it keeps, the cube
        worlds' plan cache, is the search's own)."""
        ...

    def shortcut(self, plan: np.ndarray) -> np.ndarray:
        """The plan to execute."""
        ...

    def executed_steps(self, plan: np.ndarray, planned: int) -> int:
        """Env steps the agent takes to carry out `plan` [T, D] as a composer executes it, `planned` where
        it keeps the plan's own timing (the graph composers' length limit counts these)."""
        ...

    def steps_between(self, states, tolerance: float = 0.0) -> np.ndarray:
        """Fewest env steps at top speed between every pair of `states` [N, D] ([N, N], row = from):
        the graph composers' waypoint distances."""
        ...
