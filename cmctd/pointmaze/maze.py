"""Maze geometry of OGBench's PointMaze, read from the env's map, as plain numpy.

This is the env's privileged knowledge: the evaluator (physical minimum, plan-validity metrics), the
dataset generator and the scripted oracle use it, and the `map` knowledge ablation
(`cmctd.pointmaze.knowledge`). Planners in the default `data` mode never read it. Names carry their frame: `ij`
is a (row, column) cell, `xy` a world position.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from cmctd.pointmaze.free_space import FreeSpace

#: Largest position change per env step along one axis (`qpos += 0.2 * clip(action)`).
STEP = 0.2
#: Radius of the PointMaze agent's sphere.
AGENT_RADIUS = 0.7
#: Distance to the goal at which the env reports success.
GOAL_TOLERANCE = 1.0

_NEIGHBOURS = ((-1, 0), (0, -1), (1, 0), (0, 1))
#: Wall clearance of the map's `safe` free space (the agent's radius and a margin).
SAFE_CLEARANCE = AGENT_RADIUS + 0.05


@dataclass(frozen=True, eq=False)
class MazeGeometry:
    """A grid maze: `grid[i, j] == 1` is a `unit`-sized wall block centred at `ij_to_xy((i, j))`."""

    name: str
    grid: np.ndarray
    unit: float = 4.0
    offset: float = 4.0
    radius: float = AGENT_RADIUS
    _bfs_cache: dict = field(default_factory=dict, repr=False)

    def __reduce__(self):
        """Pickled without the caches (they are rebuilt on use)."""
        return (MazeGeometry, (self.name, self.grid, self.unit, self.offset, self.radius))

    # ---- cells and coordinates -------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.grid.shape)

    def ij_to_xy(self, ij) -> np.ndarray:
        """Cell centre(s) in world coordinates; `ij` is [..., 2] (row, column)."""
        ij = np.asarray(ij, dtype=np.float64)
        return np.stack([ij[..., 1] * self.unit - self.offset, ij[..., 0] * self.unit - self.offset], axis=-1)

    def xy_to_ij(self, xy) -> np.ndarray:
        """Nearest cell of world position(s) `xy` [..., 2], as int (row, column)."""
        xy = np.asarray(xy, dtype=np.float64)
        j = np.floor((xy[..., 0] + self.offset) / self.unit + 0.5).astype(np.int64)
        i = np.floor((xy[..., 1] + self.offset) / self.unit + 0.5).astype(np.int64)
        return np.stack([i, j], axis=-1)

    def in_bounds(self, ij) -> bool:
        i, j = int(ij[0]), int(ij[1])
        return 0 <= i < self.grid.shape[0] and 0 <= j < self.grid.shape[1]

    def is_free_cell(self, ij) -> bool:
        return self.in_bounds(ij) and self.grid[int(ij[0]), int(ij[1])] == 0

    @cached_property
    def free_cells(self) -> np.ndarray:
        """All free cells, [F, 2] int, in row-major order."""
        return np.argwhere(self.grid == 0)

    @cached_property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World-xy lower and upper corners of the whole grid."""
        half = self.unit / 2
        lo = self.ij_to_xy((0, 0)) - half
        hi = self.ij_to_xy((self.grid.shape[0] - 1, self.grid.shape[1] - 1)) + half
        return lo, hi

    # ---- free space ------------------------------------------------------------------------
    def wall_clearance(self, xy) -> np.ndarray:
        """Distance from each point [..., 2] to the nearest wall block (0 inside a wall or outside the grid).

        Only the 3x3 cells around a point's own cell can be nearer than `unit / 2`, which is all the
        callers ask about (the agent radius 0.7 < 2).
        """
        xy = np.asarray(xy, dtype=np.float64)
        flat = xy.reshape(-1, 2)
        ij = self.xy_to_ij(flat)
        half = self.unit / 2
        best = np.full(len(flat), half)
        rows, cols = self.grid.shape
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                ci, cj = ij[:, 0] + di, ij[:, 1] + dj
                inside = (ci >= 0) & (ci < rows) & (cj >= 0) & (cj < cols)
                wall = np.ones(len(flat), dtype=bool)
                wall[inside] = self.grid[ci[inside], cj[inside]] == 1
                centre = self.ij_to_xy(np.stack([ci, cj], axis=-1))
                gap = np.maximum(np.abs(flat - centre) - half, 0.0)
                dist = np.hypot(gap[:, 0], gap[:, 1])
                best = np.where(wall, np.minimum(best, dist), best)
        return best.reshape(xy.shape[:-1])

    def is_free(self, xy, radius: float | None = None) -> np.ndarray:
        """Whether the agent's centre may be at `xy` [..., 2]: at least `radius` (default agent's) from walls."""
        r = self.radius if radius is None else radius
        clearance = self.wall_clearance(xy)
        return clearance >= r if r > 0 else clearance > 0

    def segment_hits_wall(self, a, b, margin: float = 0.0) -> np.ndarray:
        """Whether the straight segment(s) a -> b ([..., 2] each) pass through a wall block grown by `margin`.

        Exact slab test against every wall box; vectorised over segments and walls.
        """
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        shape = np.broadcast_shapes(a.shape, b.shape)[:-1]
        a = np.broadcast_to(a, shape + (2,)).reshape(-1, 1, 2)
        b = np.broadcast_to(b, shape + (2,)).reshape(-1, 1, 2)
        half = self.unit / 2
        if np.abs(b - a).max(initial=0.0) <= half and abs(margin) < half:
            # short segments (every plan step): only the 3x3 cells around the start can be touched
            ij = self.xy_to_ij(a[:, 0])[:, None, :] + self._around[None]       # [N, 9, 2]
            rows, cols = self.grid.shape
            inside = (ij[..., 0] >= 0) & (ij[..., 0] < rows) & (ij[..., 1] >= 0) & (ij[..., 1] < cols)
            wall = np.ones(inside.shape, dtype=bool)
            wall[inside] = self.grid[ij[..., 0][inside], ij[..., 1][inside]] == 1
            centre = self.ij_to_xy(ij)
            lo, hi = centre - half - margin, centre + half + margin
        else:
            wall = None
            lo, hi = self._wall_boxes
            lo = (lo - margin)[None]
            hi = (hi + margin)[None]
        d = b - a
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
            t1 = (lo - a) * inv
            t2 = (hi - a) * inv
        tmin = np.minimum(t1, t2)
        tmax = np.maximum(t1, t2)
        # A zero-length component: inside the slab on that axis for all t, or never.
        flat = d == 0
        inside = (a > lo) & (a < hi)
        tmin = np.where(flat, np.where(inside, -np.inf, np.inf), tmin)
        tmax = np.where(flat, np.where(inside, np.inf, -np.inf), tmax)
        enter = np.maximum(np.maximum(tmin[..., 0], tmin[..., 1]), 0.0)
        leave = np.minimum(np.minimum(tmax[..., 0], tmax[..., 1]), 1.0)
        hit = enter < leave
        if wall is not None:
            hit &= wall
        return hit.any(axis=-1).reshape(shape)

    @cached_property
    def _around(self) -> np.ndarray:
        return np.array([(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1)])

    @cached_property
    def _wall_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        centres = self.ij_to_xy(np.argwhere(self.grid == 1))
        half = self.unit / 2
        return centres - half, centres + half

    # ---- cell graph ------------------------------------------------------------------------
    def bfs(self, source) -> np.ndarray:
        """BFS cell distances from cell `source` over 4-connected free cells; -1 where unreachable."""
        key = (int(source[0]), int(source[1]))
        if key not in self._bfs_cache:
            dist = np.full(self.grid.shape, -1, dtype=np.int64)
            if self.is_free_cell(key):
                dist[key] = 0
                queue = deque([key])
                while queue:
                    i, j = queue.popleft()
                    for di, dj in _NEIGHBOURS:
                        n = (i + di, j + dj)
                        if self.is_free_cell(n) and dist[n] < 0:
                            dist[n] = dist[i, j] + 1
                            queue.append(n)
            dist.setflags(write=False)
            self._bfs_cache[key] = dist
        return self._bfs_cache[key]

    def next_cell(self, cell, goal) -> tuple[int, int]:
        """The neighbour of `cell` one BFS step closer to `goal` (OGBench's oracle subgoal rule)."""
        dist = self.bfs(goal)
        best = (int(cell[0]), int(cell[1]))
        for di, dj in _NEIGHBOURS:
            n = (int(cell[0]) + di, int(cell[1]) + dj)
            if self.is_free_cell(n) and 0 <= dist[n] < dist[best]:
                best = n
        return best

    def cell_path(self, start, goal) -> list[tuple[int, int]]:
        """Cells of a shortest 4-connected path from `start` to `goal`, both included."""
        if self.bfs(goal)[int(start[0]), int(start[1])] < 0:
            raise ValueError(f"cell {tuple(start)} cannot reach {tuple(goal)}")
        path = [(int(start[0]), int(start[1]))]
        while path[-1] != (int(goal[0]), int(goal[1])):
            path.append(self.next_cell(path[-1], goal))
        return path

    # ---- free space and the physical minimum ---------------------------------------------------
    @cached_property
    def free_space(self) -> FreeSpace:
        """The map's free space on the STEP-spaced lattice covering the grid (cell centres lie on it):
        where the agent's centre may be (`is_free`); its `safe` part keeps SAFE_CLEARANCE from walls.
        The evaluator's physical minimum, and the privileged `map` knowledge, read it."""
        lo, hi = self.bounds
        xs = np.arange(np.ceil(lo[0] / STEP), np.floor(hi[0] / STEP) + 1) * STEP
        ys = np.arange(np.ceil(lo[1] / STEP), np.floor(hi[1] / STEP) + 1) * STEP
        pts = np.stack(np.meshgrid(xs, ys, indexing="xy"), axis=-1)  # [ny, nx, 2]
        clearance = self.wall_clearance(pts)
        return FreeSpace(np.array([xs[0], ys[0]]), STEP, clearance >= self.radius, clearance >= SAFE_CLEARANCE)

    def physical_min_steps(self, start_xy, goal_xy, tolerance: float = 0.0) -> int:
        """Fewest env steps from `start_xy` to within `tolerance` of `goal_xy` at top speed; -1 if none."""
        return self.free_space.min_steps(start_xy, goal_xy, tolerance)
