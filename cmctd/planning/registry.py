"""The planner registry: the names `cmctd-cluster plan --composer` / `eval --planner` accept for every
family's worlds, built from a world's `Setup` and the shared settings (`PlannerSettings`).

`online` (the Online Composer), `replan` (MCTD-Replan-style closed loop: best-of-N over the guidance
set, replanned every `execute` steps), `df` (Diffusion Forcing: one guided plan at a time, executed
whole), `mctd` (MCTD: one tree over a single plan of the model's horizon, searched subplan by subplan,
executed) and `mctd-replan` (that search again every `execute` steps) are shared; a family may add its own (`Family.planner`: PointMaze's scripted oracle). The graph
composers (`distributed`, `preplan`) need a back end and are built in `cmctd.cluster.composers`. Which
names a world takes is its family's `planners`; the defaults that differ per family (guidance set,
tolerance, shortcut, retry, replan samples, horizon, progress rule) are its `PlannerDefaults`.
"""

from __future__ import annotations

from dataclasses import replace

from cmctd.diffusion.model_server import ModelServer
from cmctd.errors import UserError
from cmctd.planning.family import Setup
from cmctd.planning.online import OnlineComposer
from cmctd.planning.planner import Planner
from cmctd.planning.replan import DiffusionForcingPlanner, ReplanPlanner
from cmctd.planning.settings import PlannerSettings
from cmctd.search.tree import SearchSpec

#: Guidance of the Diffusion Forcing baseline (the paper's).
DF_GUIDANCE = 2.0
#: MCTD's subplans per plan: a node of its tree keeps one fifth of a sampled plan.
MCTD_SUBPLANS = 5
#: The graph composers: built over a back end (`cmctd.cluster.composers`).
GRAPH_COMPOSERS = ("distributed", "preplan")


def check_planner(name: str, setup: Setup) -> str:
    """`name` if `setup`'s family takes it, else a `UserError` listing the ones it takes."""
    if name not in setup.family.planners:
        raise UserError(f"unknown planner {name!r} for {setup.name}; choose one of: "
                        f"{', '.join(setup.family.planners)}")
    return name


def progress_rule(setup: Setup, s: PlannerSettings) -> str:
    """The progress rule of `setup`'s searches: its family's fixed one (the cube worlds': straight), else
    the settings' choice (default free); a choice the family does not take is an error, not ignored."""
    fixed = setup.defaults.progress
    if fixed and s.progress and s.progress != fixed:
        raise UserError(f"{setup.name} searches with {fixed} progress only; drop --progress {s.progress}")
    return fixed or s.progress or "free"


def search_spec(setup: Setup, s: PlannerSettings) -> SearchSpec:
    """The search spec of a composer's trees on `setup`'s world (the target is set per query)."""
    d = setup.defaults
    levels = (s.fixed_guidance,) if s.fixed_guidance is not None else tuple(s.guidance_set or d.guidance)
    dim = setup.model.config.state_dim
    progress = progress_rule(setup, s)
    return SearchSpec(target=(0.0,) * dim, guidance=levels, tolerance=d.tolerance, budget=s.budget,
                      max_concat=s.max_concat, full_horizon=d.horizon, samples=s.samples or 50,
                      ddim_steps=s.ddim_steps, fast_replanning=s.fast_replanning, progress=progress,
                      final_push=s.final_push, adopt_rollouts=s.adopt_rollouts)


def mctd_spec(setup: Setup, s: PlannerSettings) -> SearchSpec:
    """MCTD's search (the baseline C-MCTD composes beyond): the same tree over one plan of the model's
    horizon, each node one of `MCTD_SUBPLANS` subplans of it, sampled over the guidance set and
    completed by jumpy rollouts; nothing stitched past the horizon."""
    horizon = setup.model.horizon
    return replace(search_spec(setup, s), full_horizon=horizon, max_concat=MCTD_SUBPLANS,
                   subplan=horizon // MCTD_SUBPLANS)


def shortcut(setup: Setup, s: PlannerSettings) -> bool:
    """Whether executed plans are shortcut: the family's default, unless `--no-shortcut`."""
    return setup.defaults.shortcut and s.shortcut


def make_planner(name: str, setup: Setup, settings: PlannerSettings = PlannerSettings()) -> Planner:
    """Planner `name` (an in-process one: not a graph composer) for `setup`'s world."""
    check_planner(name, setup)
    own = setup.family.planner(name, setup, settings)
    if own is not None:
        return own
    d, s = setup.defaults, settings
    if name == "online":
        return OnlineComposer(ModelServer(setup.model), search_spec(setup, s), setup.knowledge,
                              shortcut=shortcut(setup, s), retry=d.retry)
    if name in ("mctd", "mctd-replan"):
        return OnlineComposer(ModelServer(setup.model), mctd_spec(setup, s), setup.knowledge,
                              shortcut=shortcut(setup, s), execute=s.execute if name == "mctd-replan" else None,
                              name=name)
    if name == "replan":
        return ReplanPlanner(setup.model, setup.knowledge, samples=s.samples or d.replan_samples, steps=s.ddim_steps,
                             execute=s.execute, scales=tuple(s.guidance_set or d.guidance),
                             shortcut=shortcut(setup, s), tolerance=d.tolerance, final_push=s.final_push)
    if name == "df":
        return DiffusionForcingPlanner(setup.model, setup.knowledge, samples=1, steps=s.ddim_steps,
                                       execute=setup.model.horizon, scales=(DF_GUIDANCE,),
                                       shortcut=shortcut(setup, s), tolerance=d.tolerance, final_push=s.final_push)
    raise UserError(f"planner {name!r} needs a back end: build it with `cmctd.cluster.composers.make_composer`")
