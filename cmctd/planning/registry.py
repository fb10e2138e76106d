"""Planner registry: the names `cmctd-cluster eval --planner` accepts.

A planner is a `cmctd.planning.planner.Planner`. Factories take the maze, the shared settings
(`PlannerSettings`) and what the planner knows of the world (`cmctd.pointmaze.knowledge`: by default estimated
from the dataset).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from cmctd.errors import UserError
from cmctd.planning.episode import Episode
from cmctd.diffusion.guidance import guidance_set
from cmctd.pointmaze.knowledge import DEFAULT_MODE, Knowledge, load_knowledge
from cmctd.diffusion.model import load_model
from cmctd.planning.online import OnlineComposer
from cmctd.planning.planner import Planner
from cmctd.pointmaze.oracle import OraclePlanner
from cmctd.planning.replan import EXECUTE_STEPS, ReplanPlanner
from cmctd.diffusion.model_server import ModelServer
from cmctd.diffusion.request import DEFAULT_STEPS
from cmctd.search.tree import SearchSpec


@dataclass(frozen=True)
class PlannerSettings:
    """Settings shared by the learned planners (each takes what it needs)."""

    checkpoint: Path | None = None
    samples: int | None = None
    ddim_steps: int = DEFAULT_STEPS
    execute: int = EXECUTE_STEPS
    budget: int = 500
    max_concat: int = 10
    fixed_guidance: float | None = None
    guidance_set: tuple[float, ...] | None = None
    progress: str = "free"
    fast_replanning: bool = True
    shortcut: bool = True
    knowledge: str = DEFAULT_MODE
    knowledge_file: Path | None = None
    plan_cache: bool = True            # cube envs: reuse successful moves (`cmctd.cube.plan_cache`)
    hold: bool = True                  # cube envs: sample plans under the hold rule (`CubeKnowledge.hold_rule`)


def search_spec(maze: str, s: PlannerSettings) -> SearchSpec:
    """The search spec of a composer's trees on `maze` (the target is set per query)."""
    if s.fixed_guidance is not None:
        levels = (s.fixed_guidance,)
    else:
        levels = tuple(s.guidance_set) if s.guidance_set else guidance_set(maze)
    return SearchSpec(target=(0.0, 0.0), guidance=levels, samples=s.samples or 50, budget=s.budget,
                      max_concat=s.max_concat, ddim_steps=s.ddim_steps, fast_replanning=s.fast_replanning,
                      progress=s.progress)


def knowledge_of(maze: str, s: PlannerSettings) -> Knowledge:
    """The knowledge `s` names for `maze` (its mode and, for `data`, its file)."""
    from cmctd.pointmaze.world import load_world

    return load_knowledge(load_world(maze), s.knowledge, s.knowledge_file)


def _online(maze: str, s: PlannerSettings, k: Knowledge) -> Planner:
    return OnlineComposer(ModelServer(load_model(maze, s.checkpoint)), search_spec(maze, s), k, shortcut=s.shortcut)


def _replan(maze: str, s: PlannerSettings, k: Knowledge) -> Planner:
    return ReplanPlanner(load_model(maze, s.checkpoint), k, samples=s.samples or 1, steps=s.ddim_steps,
                         execute=s.execute, shortcut=s.shortcut)


PLANNERS: dict[str, Callable[[str, PlannerSettings, Knowledge], Planner]] = {
    "oracle": lambda maze, s, k: OraclePlanner(),
    "replan": _replan,
    "online": _online,
}


def check_planner(name: str) -> str:
    if name not in PLANNERS:
        raise UserError(f"unknown planner {name!r}; choose one of: {', '.join(PLANNERS)}")
    return name


def make_planner(name: str, maze: str, settings: PlannerSettings = PlannerSettings(),
                 knowledge: Knowledge | None = None) -> Planner:
    """Build planner `name` for `maze`, knowing `knowledge` (default: what `settings` names)."""
    factory = PLANNERS[check_planner(name)]
    return factory(maze, settings, knowledge if knowledge is not None else knowledge_of(maze, settings))
