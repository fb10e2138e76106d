"""Maze geometry of OGBench's PointMaze, as plain numpy.

The planners never touch MuJoCo: they reason about cells, free space and wall crossings through this
module, and only the executor (`cmctd.execution`) steps the real environment. Names carry their frame:
`ij` is a (row, column) cell, `xy` a world position.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy import ndimage

#: Largest position change per env step along one axis (`qpos += 0.2 * clip(action)`).
STEP = 0.2
#: Radius of the PointMaze agent's sphere.
AGENT_RADIUS = 0.7
#: Distance to the goal at which the env reports success.
GOAL_TOLERANCE = 1.0

_NEIGHBOURS = ((-1, 0), (0, -1), (1, 0), (0, 1))
#: Targets whose travel distances a geometry keeps.
TRAVEL_CACHE = 8


@dataclass(frozen=True, eq=False)
class MazeGeometry:
    """A grid maze: `grid[i, j] == 1` is a `unit`-sized wall block centred at `ij_to_xy((i, j))`."""

    name: str
    grid: np.ndarray
    unit: float = 4.0
    offset: float = 4.0
    radius: float = AGENT_RADIUS
    _bfs_cache: dict = field(default_factory=dict, repr=False)
    _steps_cache: dict = field(default_factory=dict, repr=False)
    _travel_cache: dict = field(default_factory=dict, repr=False)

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

    # ---- physical minimum ------------------------------------------------------------------
    @cached_property
    def lattice(self) -> tuple[np.ndarray, np.ndarray]:
        """The STEP-spaced lattice covering the grid (cell centres lie on it), [ny, nx, 2], and its free
        mask: where the agent's centre may be. One env step at top speed is one 8-connected move on it."""
        lo, hi = self.bounds
        xs = np.arange(np.ceil(lo[0] / STEP), np.floor(hi[0] / STEP) + 1) * STEP
        ys = np.arange(np.ceil(lo[1] / STEP), np.floor(hi[1] / STEP) + 1) * STEP
        pts = np.stack(np.meshgrid(xs, ys, indexing="xy"), axis=-1)  # [ny, nx, 2]
        return pts, self.is_free(pts)

    @cached_property
    def lattice_clearance(self) -> np.ndarray:
        """`wall_clearance` at every lattice point, [ny, nx], computed once (shortcuts read it per plan)."""
        return self.wall_clearance(self.lattice[0])

    def lattice_indices(self, xy) -> np.ndarray:
        """(row, column) of the lattice point nearest to each of `xy` [..., 2], int [..., 2] (may lie off
        the lattice)."""
        xy = np.asarray(xy, dtype=np.float64)
        lo = self.lattice[0][0, 0]
        return np.rint((xy[..., ::-1] - lo[::-1]) / STEP).astype(np.int64)

    def lattice_index(self, xy) -> tuple[int, int]:
        """The (row, column) of the lattice point nearest to one point `xy` (may lie off the lattice)."""
        i, j = self.lattice_indices(xy)
        return int(i), int(j)

    def step_field(self, goal_xy, tolerance: float = 0.0, until_xy=None, free: np.ndarray | None = None
                   ) -> np.ndarray:
        """Minimum env steps from every lattice point to within `tolerance` of `goal_xy` (-1: unreachable).

        One env step moves at most STEP per axis, so on the STEP lattice a step is one 8-connected move:
        BFS by repeated 3x3 dilation through free lattice points is the shortest collision-free path in
        steps. With `until_xy` the search stops once that point has its distance; `free` (a lattice
        mask) narrows where the path may go.
        """
        stop = self.lattice_index(until_xy) if until_xy is not None else None
        pts, walkable = self.lattice
        if free is not None:
            walkable = free
        goal_xy = np.asarray(goal_xy, dtype=np.float64)
        frontier = walkable & (np.linalg.norm(pts - goal_xy, axis=-1) <= max(tolerance, STEP / 2))
        dist = np.full(walkable.shape, -1, dtype=np.int64)
        dist[frontier] = 0
        visited = frontier.copy()
        k = 0
        structure = np.ones((3, 3), dtype=bool)
        while frontier.any():
            k += 1
            rows, cols = np.nonzero(frontier)        # dilate only around the wavefront: it is thin
            box = (slice(max(rows.min() - 1, 0), rows.max() + 2), slice(max(cols.min() - 1, 0), cols.max() + 2))
            grown = ndimage.binary_dilation(frontier[box], structure) & walkable[box] & ~visited[box]
            frontier = np.zeros_like(frontier)
            frontier[box] = grown
            dist[box][grown] = k
            visited[box] |= grown
            if stop is not None and self._on_lattice(stop) and dist[stop] >= 0:
                break
        return dist

    def fastest_path(self, start_xy, goal_xy, free: np.ndarray | None = None) -> np.ndarray | None:
        """A fewest-steps path `start_xy` -> `goal_xy` at top speed through the lattice mask `free`
        (default: all free space), [T, 2] with both ends, one env step apart; None if there is none.

        Descends the step field; among equally short moves it keeps the previous direction, so the
        path runs straight where it can."""
        start_xy = np.asarray(start_xy, dtype=np.float64)
        goal_xy = np.asarray(goal_xy, dtype=np.float64)
        pts, walkable = self.lattice
        free = walkable if free is None else free
        here, there = self.lattice_index(start_xy), self.lattice_index(goal_xy)
        if not (self._on_lattice(here) and self._on_lattice(there)):
            return None
        free = free.copy()
        free[here] = free[there] = True
        dist = self.step_field(pts[there], until_xy=pts[here], free=free)
        if dist[here] < 0:
            return None
        rows, cols = dist.shape
        path, heading = [here], (0, 0)
        while dist[here] > 0:
            moves = [(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1)
                     if 0 <= here[0] + di < rows and 0 <= here[1] + dj < cols
                     and dist[here[0] + di, here[1] + dj] == dist[here] - 1]
            heading = heading if heading in moves else moves[0]
            here = (here[0] + heading[0], here[1] + heading[1])
            path.append(here)
        out = np.array([start_xy] + [pts[ix] for ix in path] + [goal_xy])
        keep = np.r_[True, np.abs(np.diff(out, axis=0)).max(axis=1) > 1e-9]   # the ends may be lattice points
        return out[keep]

    def _on_lattice(self, index: tuple[int, int]) -> bool:
        shape = self.lattice[1].shape
        return 0 <= index[0] < shape[0] and 0 <= index[1] < shape[1]

    def steps_from(self, goal_xy, points, tolerance: float = 0.0) -> np.ndarray:
        """Fewest env steps from each of `points` [N, 2] to within `tolerance` of `goal_xy` ([N]; -1:
        unreachable or off the maze): one step field, read at the points."""
        field = self.step_field(goal_xy, tolerance)
        index = self.lattice_indices(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        inside = (index >= 0).all(axis=1) & (index < field.shape).all(axis=1)
        out = np.full(len(index), -1, dtype=np.int64)
        out[inside] = field[index[inside, 0], index[inside, 1]]
        return out

    def travel_distance(self, target_xy, tolerance: float = 0.0) -> "TravelDistance":
        """How far, through free space, every point is from within `tolerance` of `target_xy` (cached for
        the last few targets: the trees of one query share their target)."""
        key = (tuple(np.round(np.asarray(target_xy, dtype=np.float64), 6)), float(tolerance))
        cache = self._travel_cache
        if key not in cache:
            if len(cache) >= TRAVEL_CACHE:
                cache.pop(next(iter(cache)))
            cache[key] = TravelDistance.of(self, target_xy, tolerance)
        return cache[key]

    def physical_min_steps(self, start_xy, goal_xy, tolerance: float = 0.0) -> int:
        """Fewest env steps from `start_xy` to within `tolerance` of `goal_xy` at top speed; -1 if none."""
        index = self.lattice_index(start_xy)
        if not self._on_lattice(index):
            return -1
        key = (index, tuple(np.round(np.asarray(goal_xy, dtype=np.float64), 6)), tolerance)
        if key not in self._steps_cache:
            self._steps_cache[key] = int(self.step_field(goal_xy, tolerance, until_xy=start_xy)[index])
        return self._steps_cache[key]


@dataclass(frozen=True, eq=False)
class TravelDistance:
    """Distance to a target along free space, readable at any point: the top-speed step field in world
    units (steps x STEP), where a point the agent's centre cannot occupy (a plan frame hugging a wall)
    reads its nearest free lattice point plus the gap. Unreachable points read `inf`."""

    geometry: MazeGeometry
    metres: np.ndarray          # [ny, nx] float32: distance of the nearest point with a value
    gap_to: np.ndarray          # [2, ny, nx]: that point's lattice index

    @classmethod
    def of(cls, geometry: MazeGeometry, target_xy, tolerance: float = 0.0) -> "TravelDistance":
        steps = geometry.step_field(target_xy, tolerance)
        known = steps >= 0
        if not known.any():
            raise ValueError(f"no free point near {tuple(np.round(target_xy, 2))}")
        nearest = ndimage.distance_transform_edt(~known, return_distances=False, return_indices=True)
        metres = np.where(known, steps * STEP, np.inf)[nearest[0], nearest[1]].astype(np.float32)
        return cls(geometry, metres, nearest)

    def __call__(self, xy) -> np.ndarray:
        """Distances of points `xy` [..., 2] (points off the lattice read its edge)."""
        xy = np.asarray(xy, dtype=np.float64)
        ij = np.clip(self.geometry.lattice_indices(xy), 0, np.array(self.metres.shape) - 1)
        i, j = ij[..., 0], ij[..., 1]
        anchor = self.geometry.lattice[0][self.gap_to[0][i, j], self.gap_to[1][i, j]]
        return self.metres[i, j] + np.linalg.norm(xy - anchor, axis=-1)
