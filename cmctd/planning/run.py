"""One executed run, as every family's runs are recorded: its result (`RunResult`, what results.json
holds) and the finished episode with the trace of the planner's search (`Run`, what pictures draw)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from cmctd.planning.episode import Episode
from cmctd.planning.planner import SearchTrace


@dataclass
class RunResult:
    """One executed item. physical_min: the evaluator's reference for executed steps (0: none); checks:
    the evaluator's checks of the executed plans (`Family.plan_checks`)."""

    world: str
    planner: str
    query: str
    seed: int
    success: bool
    steps: int
    physical_min: int
    planning_time: float
    exec_time: float
    start_xy: list[float]
    goal_xy: list[float]
    stats: dict = field(default_factory=dict)
    knowledge: str = "data"
    checks: dict = field(default_factory=dict)

    @property
    def steps_ratio(self) -> float | None:
        return self.steps / self.physical_min if self.success and self.physical_min > 0 else None

    def to_json(self) -> dict:
        d = asdict(self)
        d["steps_ratio"] = self.steps_ratio
        return d


@dataclass(frozen=True)
class Run:
    """One executed item: its result, the finished episode (executed plans and path) and the trace of
    the planner's search."""

    result: RunResult
    episode: Episode
    trace: SearchTrace
