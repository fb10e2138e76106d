"""The settings every family's learned planners share (`--samples`, `--budget`, `--knowledge`, ...): one
record from the command line to the registry and each family's `load`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cmctd.diffusion.request import DEFAULT_STEPS
from cmctd.planning.replan import EXECUTE_STEPS
from cmctd.search.knowledge import DEFAULT_MODE


@dataclass(frozen=True)
class PlannerSettings:
    """Settings shared by the learned planners of every family (each takes what it needs)."""

    checkpoint: Path | None = None
    samples: int | None = None
    ddim_steps: int = DEFAULT_STEPS
    execute: int = EXECUTE_STEPS
    budget: int = 500
    max_concat: int = 10
    fixed_guidance: float | None = None
    guidance_set: tuple[float, ...] | None = None
    progress: str | None = None       # None: the family's rule, else "free"
    final_push: bool = True
    fast_replanning: bool = True
    adopt_rollouts: bool = True
    shortcut: bool = True
    knowledge: str = DEFAULT_MODE
    knowledge_file: Path | None = None
