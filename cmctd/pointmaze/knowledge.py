"""What a planner knows about its world: the one seam between the planners and the world's layout.

The setting is offline goal-conditioned RL: a planner learns the world from its dataset and nothing
else. Every question a search, a shortcut, a graph build or a query asks about the world goes through a
`Knowledge`: is this plan physically plausible (no jump beyond the warp threshold, no step outside free
space), how far is a point from the target (progress), what path at top speed stays inside a plan's
corridor (the shortcut), how many steps separate two waypoints. Four modes answer them:

- `data` (default): free space and the speed limit estimated from the offline dataset alone
  (`cmctd.pointmaze.occupancy`, shipped per maze as a knowledge file, `cmctd.pointmaze.knowledge_file`).
- `paper`: the paper's agent (MCTD's reward): only the warp test (a jump > 1.0 per axis), straight-line
  progress, the raw plan executed; it knows no free space.
- `map`: the env's wall layout (exact wall test, free space from the map). Privileged: an ablation only,
  labelled as such wherever it is printed.
- `paper-map`: the paper's agent whose warp test also refuses a step through a wall of the env map.
  Privileged: it rejects exactly the samples a model that had learned the walls would not draw, so it
  measures what the paper's agent would do with such a model (a ceiling, not a planner).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from cmctd.pointmaze.free_space import FreeSpace
from cmctd.pointmaze.paths import shortcut
from cmctd.search.knowledge import LABELS, PRIVILEGED
from cmctd.pointmaze.objective import TargetObjective

if TYPE_CHECKING:
    from cmctd.pointmaze.maze import MazeGeometry

#: MCTD's warp threshold (per axis, per step), the paper mode's only plausibility test.
PAPER_WARP = 1.0
#: The data and map modes' warp threshold, as a multiple of the speed limit: sampling projects plans
#: onto the speed limit, so only a plan that was not projected can exceed it.
WARP_SLACK = 1.25


@dataclass(frozen=True, eq=False)
class Knowledge:
    """world_name: the maze's name; mode: one of MODES; speed: the per-axis top speed per env step;
    free: free space (None for the paper's agent); walls: the env map's exact wall test (the
    privileged modes, `map` and `paper-map`, only);
    key: a content hash of all of it (workers cache derived tables by it); source: where it came from;
    clearance: how far inside the safe free space shortcuts keep where they can (`paths.shortcut`: 0 for
    the point, whose positions are the data's; more for a wider body, set by its family); pace: how far
    the executing body moves per env step along the route it is given, where that is not the plan's own
    timing (0: the point, which tracks a plan's steps; the ant walks any route at its gait's pace), so
    that a composer's length limit counts the steps the body will take (`executed_steps`)."""

    world_name: str
    mode: str
    speed: float
    free: FreeSpace | None = None
    walls: MazeGeometry | None = None
    key: str = ""
    source: str = ""
    clearance: float = 0.0
    pace: float = 0.0

    @property
    def label(self) -> str:
        return LABELS[self.mode]

    @property
    def privileged(self) -> bool:
        return self.walls is not None

    @property
    def paper_agent(self) -> bool:
        """Whether this is the paper's agent (warp-only plausibility, no free space, raw plans)."""
        return self.free is None

    @property
    def warp(self) -> float:
        """Per-axis jump between consecutive plan states above which a plan is implausible."""
        return PAPER_WARP if self.paper_agent else WARP_SLACK * self.speed

    @property
    def step_limit(self) -> float | None:
        """The per-axis increment bound sampling projects plans onto (None: no projection)."""
        return None if self.paper_agent else self.speed

    def describe(self) -> dict:
        """What results files record about the knowledge a planner used."""
        return {"mode": self.mode, "label": self.label, "privileged": self.privileged, "source": self.source,
                "key": self.key, "speed": round(self.speed, 6), "warp": round(self.warp, 6)}

    # ---- the questions -----------------------------------------------------------------------
    def blocked(self, a, b) -> np.ndarray:
        """Whether the plan steps a -> b ([..., 2] each) leave free space (paper mode: never; the map modes:
        through a wall of the env map)."""
        a = np.asarray(a, dtype=np.float64)
        if self.walls is not None:
            return self.walls.segment_hits_wall(a, b)
        if self.free is None:
            return np.zeros(np.broadcast_shapes(a.shape, np.shape(b))[:-1], dtype=bool)
        return self.free.segments_leave(a, b, "near")

    def distance(self, target_xy, tolerance: float = 0.0) -> Callable[[np.ndarray], np.ndarray]:
        """Distance to `target_xy` readable at any points [..., 2]: through free space (data, map), or
        in a straight line (paper)."""
        target = np.asarray(target_xy, dtype=np.float64)
        if self.free is None:
            return lambda xy: np.linalg.norm(np.asarray(xy, dtype=np.float64) - target, axis=-1)
        return self.free.travel_distance(target, tolerance)

    def objective(self, spec):
        """What a search tree with `spec` searches toward (`cmctd.search.objective`): its target point, with
        progress through known free space (`spec.progress == "free"`) or in a straight line (also the
        rollouts of `"novelty"`, which ranks the other plans by new ground: `cmctd.search.novelty`)."""
        target = np.asarray(spec.target, dtype=np.float64)
        distance = (self.distance(target, spec.tolerance) if spec.progress == "free"
                    else lambda xy: np.linalg.norm(np.asarray(xy) - target, axis=-1))
        return TargetObjective(self, spec, distance)

    def steps_from(self, goal_xy, points, tolerance: float = 0.0) -> np.ndarray:
        """Fewest env steps at top speed from each of `points` [N, 2] to within `tolerance` of `goal_xy`
        ([N]; -1: unreachable). Paper mode: the straight line at the speed limit."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if self.free is None:
            d = np.linalg.norm(points - np.asarray(goal_xy, dtype=np.float64), axis=-1) - tolerance
            return np.ceil(np.maximum(d, 0.0) / self.speed).astype(np.int64)
        return self.free.steps_from(goal_xy, points, tolerance)

    def steps_between(self, points, tolerance: float = 0.0) -> np.ndarray:
        """`steps_from` between every pair of `points` [N, 2] ([N, N], row = from)."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        return np.stack([self.steps_from(p, points, tolerance) for p in points], axis=1)

    def shortcut(self, plan: np.ndarray) -> np.ndarray:
        """The plan to execute: its shortcut at top speed through known free space (`cmctd.pointmaze.paths`);
        the raw plan in paper mode (which knows no free space)."""
        if self.free is None:
            return np.asarray(plan, dtype=np.float64)
        return shortcut(self.free, plan, clearance=self.clearance)


    def executed_steps(self, plan: np.ndarray, planned: int) -> int:
        """Env steps the body takes to carry out `plan` [T, D] of `planned` steps as a composer executes
        it: its shortcut's steps (the point tracks the shortcut, re-timed at top speed), or with a `pace`
        the length of its shortcut route (xy) over the pace; `planned` in paper mode (no shortcut)."""
        plan = np.asarray(plan, dtype=np.float64)
        if len(plan) < 2 or (self.pace <= 0 and self.free is None):
            return planned
        if self.pace <= 0:
            return len(self.shortcut(plan)) - 1
        route = self.shortcut(plan)[:, :2]
        return int(np.ceil(np.linalg.norm(np.diff(route, axis=0), axis=1).sum() / self.pace))


def content_key(*parts) -> str:
    """A short content hash of strings, numbers and arrays."""
    h = hashlib.sha256()
    for p in parts:
        h.update(np.ascontiguousarray(p).tobytes() if isinstance(p, np.ndarray) else str(p).encode())
        h.update(b"|")
    return h.hexdigest()[:16]


def from_map(world) -> Knowledge:
    """The privileged ablation: the env's map (free space and the exact wall test)."""
    return from_geometry(world.geometry, f"env map of {world.env_id}")


def from_geometry(geometry: MazeGeometry, source: str = "") -> Knowledge:
    """`map` knowledge of a `MazeGeometry` (the env's map, or a hand-made maze in tests)."""
    free = geometry.free_space
    return Knowledge(geometry.name, "map", free.step, free, geometry,
                     content_key("map", geometry.name, geometry.grid, geometry.unit, geometry.offset),
                     f"{source or 'map of ' + geometry.name} ({PRIVILEGED})")


def paper(data: Knowledge) -> Knowledge:
    """The paper's agent: no free space, MCTD's warp test; the speed (for straight-line step counts)
    from the dataset."""
    return Knowledge(data.world_name, "paper", data.speed, key=content_key("paper", data.world_name, data.speed),
                     source="no free space (the paper's reward)")


def paper_with_map(data: Knowledge, geometry: MazeGeometry) -> Knowledge:
    """The paper's agent with the env map's wall test (privileged): a ceiling for a model that never
    samples through a wall; everything else is the paper's agent's."""
    return Knowledge(data.world_name, "paper-map", data.speed, walls=geometry,
                     key=content_key("paper-map", data.world_name, data.speed, geometry.grid, geometry.unit,
                                     geometry.offset),
                     source=f"no free space, walls of the env map of {geometry.name} ({PRIVILEGED})")
