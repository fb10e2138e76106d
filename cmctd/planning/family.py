"""A world family behind one record: what shared code (planners, runtime, harness, CLI) asks of
PointMaze, cube or Visual PointMaze, so that it never asks which family it serves.

A family knows its world names (OGBench's dataset names and short forms), loads a `Setup` for one world
and the planner settings (world, model, knowledge, model-server factory), turns the command line's
queries or tasks into items, makes a fresh episode for an item and a seed, computes the evaluator's
reference for executed steps (or has none), draws a run and carries its planners' defaults
(`PlannerDefaults`). A new family is one sub-package with a `FAMILY` record and one line in
`cmctd.families` (the checklist: docs/architecture.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator, Mapping, Protocol, Sequence

import numpy as np

from cmctd.planning.episode import Episode
from cmctd.planning.planner import Planner
from cmctd.planning.run import Run
from cmctd.planning.settings import PlannerSettings
from cmctd.search.knowledge import GOAL_TOLERANCE, WorldKnowledge

if TYPE_CHECKING:                           # torch: only for type checkers (trees unpickle worlds without it)
    from cmctd.diffusion.model import PlannerModel
    from cmctd.diffusion.model_server import ModelServer


@dataclass(frozen=True)
class PlannerDefaults:
    """What a family's planners default to. guidance: the guidance set; tolerance: the search's arrival
    radius; shortcut: executed plans are shortcut through the known free space (off: as planned);
    retry: a run that ends short searches again from where it stopped; replan_samples: candidates per
    round of the `replan` baseline; horizon: the full plan horizon a search may fill (L); progress: the
    progress rule every search uses (None: the settings' choice, `--progress`; set, another choice is an
    error: `cmctd.planning.registry.progress_rule`); edge_limits:
    the Preplan graph build's per-edge (iterations, concatenations), the paper's appendix C."""

    guidance: tuple[float, ...]
    tolerance: float = GOAL_TOLERANCE
    shortcut: bool = True
    retry: bool = False
    replan_samples: int = 1
    horizon: int = 1000
    progress: str | None = None
    edge_limits: tuple[int, int] = (20, 2)


@dataclass(frozen=True)
class WorldOption:
    """A command-line flag that only one family's worlds take (`--controller`, `--vision`, ...): `dest` is
    its key in the options a family's `load` reads; `path` takes a file, else it is a switch; `commands`
    are the sub-commands that offer it."""

    flag: str
    dest: str
    help: str
    path: bool = False
    commands: tuple[str, ...] = ("plan", "eval")
    #: the metavar of the word it takes (a world's name), where it takes one that is not a path
    word: str | None = None


@dataclass(frozen=True)
class ItemSpec:
    """What the command line asks to run: OGBench's tasks, one cell pair, or random cell pairs; and the
    protocol (`noisy`: OGBench's start / goal noise)."""

    tasks: tuple[int, ...] | None = None
    start_cell: str | None = None
    goal_cell: str | None = None
    random_pairs: int = 0
    pairs_seed: int = 0
    noisy: bool = False


#: `progress(description, total)` -> a callback a long job calls with the count done so far (the CLI's bars).
Progress = Callable[[str, int], Callable[[int], None]]


@dataclass(frozen=True)
class DatasetRequest:
    """How much data `Family.make_dataset` makes: episodes (None: the family's default), validation
    episodes (None: the family's default), the generator's seed and processes (None: the CPUs)."""

    episodes: int | None = None
    val_episodes: int | None = None
    seed: int = 0
    workers: int | None = None


@dataclass(frozen=True)
class TrainingSet:
    """What a family's planner is trained on: planned-state episodes per split ('train', 'val': [E, L, D]),
    the network's configuration, the world's flags in the recorded command, where a checkpoint of it
    ships (None: nowhere), what the planner learns of its world beside the network (`info`), and the
    default share of training windows that start at an episode's reset; `init_from`: other planners
    whose checkpoints may start this training (`--init`; the cube move planner from cube-single's, which
    plans the same state); `out_name`: the checkpoint's default file name where it is not `name`'s (a
    PointMaze planner of another horizon)."""

    name: str
    data: Mapping[str, np.ndarray]
    net_config: Any
    flags: str
    shipped: Path | None = None
    info: dict = field(default_factory=dict)
    first_frames: float = 0.0
    init_from: tuple[str, ...] = ()
    out_name: str | None = None


@dataclass(frozen=True)
class ControllerJudging:
    """How `train-controller` judges a controller: the judge's seed, its held-out starts, the window it
    tracks (None: the family's default) and its success radius (None: the family's default)."""

    seed: int = 0
    starts: int = 200
    window: int | None = None
    tolerance: float | None = None


@dataclass(frozen=True)
class ControllerTask:
    """What `train-controller` trains and judges for one world (`Family.controller_task`): the world the
    controller acts in, the checkpoint's default name and the default gradient steps; `episodes()` loads
    what it is trained on (train observations, actions, validation observations, actions), read only
    when it trains; `options` go to `train_controller`; `flags` and `data` are recorded in the checkpoint
    (the command's world flags, the datasets it saw); `judge(controller, judging)` yields the judge's
    JSON rows, or is None where the controller is judged elsewhere, as `note` says (`{out}`: the file)."""

    world: Any
    name: str
    steps: int
    episodes: Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
    judge: Callable[[Any, ControllerJudging], Iterator[dict]] | None
    options: Mapping[str, Any] = field(default_factory=dict)
    flags: str = ""
    data: tuple[str, ...] | None = None
    note: str | None = None


def world_named(name: str, worlds: tuple[str, ...], suffixes: tuple[str, ...]) -> str | None:
    """The one of `worlds` (short names) that `name` is, by itself or with one of OGBench's suffixes
    (`-stitch-v0`, `-play-v0`, ...); None when it is none of them."""
    for world in worlds:
        if name == world or name in (world + s for s in suffixes):
            return world
    return None


@dataclass(frozen=True, eq=False)
class Setup:
    """One world's learned files, loaded: what every planner is built from. name: the world as results
    record it ('pointmaze-giant', 'cube-double', 'visual-pointmaze-medium'); world: the family's world
    record (episodes, pictures, the evaluator); server: a picklable factory of a model server over the
    planner (a model-server actor builds its own, and rebuilds it on restart); about: what results
    files record of the learned files; extras: the family's own loaded parts and settings (the cube
    controller; the visual world's vision model)."""

    family: "Family"
    name: str
    world: Any
    model: "PlannerModel | None"
    knowledge: WorldKnowledge | None
    defaults: PlannerDefaults
    server: Callable[[], "ModelServer"] | None = None
    about: dict = field(default_factory=dict)
    extras: Mapping[str, Any] = field(default_factory=dict)


class Family(Protocol):
    #: the family's name ('pointmaze', 'cube', 'visual')
    name: str
    #: the planners its worlds take; `plan_default` / `eval_default` are what `plan` / `eval` run unnamed
    planners: tuple[str, ...]
    plan_default: str
    eval_default: str
    #: flags only its worlds take
    options: tuple[WorldOption, ...]
    #: what `physical_min`'s reference is called where a run is reported ('physical minimum')
    reference: str

    def worlds(self) -> tuple[str, ...]:
        """Its worlds' short names, as `--env` takes them."""
        ...

    def resolve(self, name: str) -> str | None:
        """The short name of world `name` (a short form or one of OGBench's dataset names), None if the
        family has no such world."""
        ...

    def load(self, world: str, settings: PlannerSettings, options: Mapping[str, Any]) -> Setup:
        """The learned files of `world` (checked; bad ones are one `UserError`)."""
        ...

    def items(self, setup: Setup, spec: ItemSpec) -> list:
        """The queries or tasks `spec` names, checked (what the family cannot run is one `UserError`)."""
        ...

    def label(self, item) -> str:
        """An item as results name it ('task3', 'cells(1,1)->(5,5)')."""
        ...

    def episode(self, setup: Setup, item, seed: int, *, max_steps: int | None, noisy: bool) -> Episode:
        """A fresh episode in the real env (max_steps None: the family's limit)."""
        ...

    def physical_min(self, setup: Setup, episode: Episode) -> int:
        """The evaluator's reference for executed steps (0: none)."""
        ...

    def plan_checks(self, setup: Setup, episode: Episode) -> dict:
        """The evaluator's checks of the plans an episode executed, with what the planner may not read
        (the env map): JSON numbers results record per run ({} where the family has none)."""
        ...

    def endpoints(self, episode: Episode) -> tuple[Sequence[float], Sequence[float]]:
        """The start and the goal as results record them."""
        ...

    def waypoints(self, setup: Setup) -> np.ndarray:
        """The Distributed Composer's tree origins besides the start (states [K, D])."""
        ...

    def planner(self, name: str, setup: Setup, settings: PlannerSettings) -> Planner | None:
        """A planner of the family's own (PointMaze's scripted oracle), None for the shared ones."""
        ...

    def record(self, setup: Setup, episode: Episode) -> dict:
        """What `plan` writes of an executed episode beside its result: plans, executed states."""
        ...

    def draw(self, path: Path, setup: Setup, run: Run, planner: Planner, title: str) -> None:
        """A run's PNG."""
        ...

    # ---- the offline files: datasets, training sets, knowledge, waypoints ------------------------------
    #: whether `train` makes a missing dataset first (cheap ones only)
    dataset_on_demand: bool

    def files_name(self, world: str) -> str:
        """The name `world`'s files record and are named by ('giant' for pointmaze-giant)."""
        ...

    def dataset_path(self, world: str) -> Path:
        """Where `world`'s training dataset is made by default (the validation split beside it)."""
        ...

    def make_dataset(self, world: str, train: Path, request: DatasetRequest, progress: Progress) -> str:
        """Make the training and validation splits of `world`'s dataset (`train` and the file beside it);
        returns what was made, as the CLI reports it ('5000 + 500 episodes')."""
        ...

    def dataset_stats(self, world: str, path: Path) -> dict:
        """One split's statistics against its protocol (JSON)."""
        ...

    def training_set(self, world: str, dataset: Path | None, out: Path | None, d_model: int, layers: int,
                     options: Mapping[str, Any], note: Callable[[str], None]) -> TrainingSet:
        """What `world`'s planner is trained on, from `dataset` (None: the default one); `out`: where the
        checkpoint goes when named (files made beside it go there too); `note`: progress lines."""
        ...

    def make_knowledge(self, world: str, dataset: Path | None, out: Path | None, options: Mapping[str, Any]) -> dict:
        """Estimate what `world`'s planners know from its dataset alone and write it (`out`, else the
        default file); returns the summary `knowledge` prints."""
        ...

    def make_waypoints(self, world: str, dataset: Path | None, out: Path | None, count: int | None, seed: int) -> str:
        """Compute and write `world`'s graph-composer waypoints; returns what `waypoints` prints."""
        ...

    def controller_task(self, world: str, dataset: Path | None, options: Mapping[str, Any]) -> ControllerTask:
        """What `train-controller` trains and judges for `world`, from `dataset` (None: the default one);
        a family without a learned controller says so in one `UserError`."""
        ...
