"""The visual planners `cmctd-cluster eval --env visual-pointmaze-*` / `plan --env` accept, and what they
are built from: the vision checkpoint (VAE, position estimator, inverse dynamics), the planner over its
states and the knowledge estimated from its positions (`cmctd.visual.files`).

Planners: `online` (the Online Composer: PointMaze's search tree over estimated positions, the guidance
set {0, 0.1, 0.5, 1, 2} of the paper's visual experiment; a run that ends short of the goal searches
again from where it stopped while the step limit allows, since the learned controller drifts from the
plan) and `replan` (MCTD-Replan-style: best-of-N over the guidance set, replanned every `execute` steps).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cmctd.errors import UserError
from cmctd.pointmaze.maze import GOAL_TOLERANCE
from cmctd.diffusion.model import PlannerModel
from cmctd.diffusion.model_server import ModelServer
from cmctd.planning.online import OnlineComposer
from cmctd.planning.planner import Planner
from cmctd.planning.registry import PlannerSettings
from cmctd.planning.replan import ReplanPlanner
from cmctd.search.tree import SearchSpec
from cmctd.visual.vision import VisionModel
from cmctd.visual.world import VisualWorld, load_visual_world
from cmctd.visual.files import (knowledge_path, load_visual_knowledge, load_visual_planner, load_world_vision,
                                planner_path, vision_path)
from cmctd.visual.knowledge import VisualKnowledge

VISUAL_PLANNERS = ("online", "replan")
#: The paper's guidance set for the visual maze (appendix C), for every planner.
VISUAL_GUIDANCE = (0.0, 0.1, 0.5, 1.0, 2.0)
#: Candidates per round of the `replan` baseline (two per level of the guidance set).
REPLAN_SAMPLES = 10


@dataclass(frozen=True)
class VisualSetup:
    """A visual env's learned files, loaded, and where they are (a model-server actor loads its own)."""

    world: VisualWorld
    vision: VisionModel
    model: PlannerModel
    knowledge: VisualKnowledge
    files: VisualFiles


@dataclass(frozen=True)
class VisualFiles:
    vision: Path
    planner: Path
    knowledge: Path


def load_visual_setup(env: str, checkpoint: Path | None = None, vision: Path | None = None,
                      knowledge: Path | None = None) -> VisualSetup:
    world = load_visual_world(env)
    files = VisualFiles(vision_path(world, vision), planner_path(world, checkpoint), knowledge_path(world, knowledge))
    v = load_world_vision(world, files.vision)
    model = load_visual_planner(world, v, files.planner)
    k = VisualKnowledge(world, load_visual_knowledge(world, files.knowledge), v.state_dim)
    return VisualSetup(world, v, model, k, files)


def load_visual_server(env: str, files: VisualFiles) -> ModelServer:
    """A model server over `env`'s planner (checked against its vision checkpoint): the factory a
    model-server actor is built from, so a restarted actor rebuilds it."""
    world = load_visual_world(env)
    return ModelServer(load_visual_planner(world, load_world_vision(world, files.vision), files.planner))


def visual_search_spec(setup: VisualSetup, s: PlannerSettings) -> SearchSpec:
    levels = (s.fixed_guidance,) if s.fixed_guidance is not None else tuple(s.guidance_set or VISUAL_GUIDANCE)
    return SearchSpec(target=(0.0,) * setup.vision.state_dim, guidance=levels, tolerance=GOAL_TOLERANCE,
                      budget=s.budget, max_concat=s.max_concat, samples=s.samples or 50, ddim_steps=s.ddim_steps,
                      fast_replanning=s.fast_replanning, progress=s.progress)


def make_visual_planner(name: str, setup: VisualSetup, s: PlannerSettings) -> Planner:
    if name not in VISUAL_PLANNERS:
        raise UserError(f"unknown visual planner {name!r}; choose one of: {', '.join(VISUAL_PLANNERS)}")
    if name == "online":
        return OnlineComposer(ModelServer(setup.model), visual_search_spec(setup, s), setup.knowledge,
                              shortcut=False, retry=True)
    return ReplanPlanner(setup.model, setup.knowledge, samples=s.samples or REPLAN_SAMPLES, steps=s.ddim_steps,
                         execute=s.execute, scales=tuple(s.guidance_set or VISUAL_GUIDANCE), shortcut=False)
