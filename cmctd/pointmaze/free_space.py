"""Free space on a lattice one top-speed step apart: where the agent's centre may be, and how many env
steps it takes to get anywhere.

A `FreeSpace` is a boolean mask over a lattice whose spacing is the agent's per-axis top speed per env
step, so one 8-connected move on it is one env step at full speed: breadth-first search over the mask
is the fewest-steps collision-free path. The same machinery serves whatever the mask comes from: the
occupancy a planner estimated from its dataset (`cmctd.pointmaze.occupancy`, the default knowledge), or the env's
map (`MazeGeometry.free_space`, for the evaluator's physical minimum and the privileged ablation).
`safe` is the part a shortcut may use (a margin inside `mask`); `near` (default: `mask`) is where a
plan's frames may lie and still count as plausible (the data estimate grows `mask` by a tolerance).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

#: Targets whose travel distances a free space keeps.
TRAVEL_CACHE = 8


@dataclass(frozen=True, eq=False)
class FreeSpace:
    """mask[i, j]: the lattice point `origin + step * (j, i)` (x, y) is free; safe ⊆ mask ⊆ near."""

    origin: np.ndarray
    step: float
    mask: np.ndarray
    safe: np.ndarray
    near: np.ndarray | None = None
    _steps_cache: dict = field(default_factory=dict, repr=False)
    _travel_cache: dict = field(default_factory=dict, repr=False)

    def __reduce__(self):
        """Pickled (it travels in every Ray tree call) without the caches, which can be megabytes and are
        rebuilt on use, and with its masks as bits: 21 KB instead of 170 KB on giant."""
        near = None if self.near is None else np.packbits(self.near)
        return (_unpack, (self.origin, self.step, self.mask.shape, np.packbits(self.mask), np.packbits(self.safe),
                          near))

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.mask.shape)

    @cached_property
    def points(self) -> np.ndarray:
        """World xy of every lattice point, [ny, nx, 2]."""
        ny, nx = self.mask.shape
        xs = self.origin[0] + self.step * np.arange(nx)
        ys = self.origin[1] + self.step * np.arange(ny)
        return np.stack(np.meshgrid(xs, ys, indexing="xy"), axis=-1)

    # ---- points ----------------------------------------------------------------------------
    def indices(self, xy) -> np.ndarray:
        """(row, column) of the lattice point nearest to each of `xy` [..., 2], int [..., 2] (may lie off
        the lattice)."""
        xy = np.asarray(xy, dtype=np.float64)
        return np.rint((xy[..., ::-1] - self.origin[::-1]) / self.step).astype(np.int64)

    def index(self, xy) -> tuple[int, int]:
        i, j = self.indices(xy)
        return int(i), int(j)

    def on_lattice(self, index) -> bool:
        return 0 <= index[0] < self.mask.shape[0] and 0 <= index[1] < self.mask.shape[1]

    def read(self, grid: np.ndarray, xy, outside=False) -> np.ndarray:
        """`grid` [ny, nx] at the lattice point nearest to each of `xy` [..., 2]; `outside` off the lattice."""
        ij = self.indices(xy)
        inside = (ij >= 0).all(axis=-1) & (ij < np.array(grid.shape)).all(axis=-1)
        clipped = np.clip(ij, 0, np.array(grid.shape) - 1)
        return np.where(inside, grid[clipped[..., 0], clipped[..., 1]], outside)

    def region(self, which: str) -> np.ndarray:
        """The lattice mask 'mask', 'safe' or 'near'."""
        if which == "near":
            return self.mask if self.near is None else self.near
        return {"mask": self.mask, "safe": self.safe}[which]

    def contains(self, xy, which: str = "mask") -> np.ndarray:
        """Whether each point of `xy` [..., 2] lies in region `which` (its nearest lattice point does)."""
        return self.read(self.region(which), xy).astype(bool)

    def segments_leave(self, a, b, which: str = "mask") -> np.ndarray:
        """Whether the straight segments a -> b ([..., 2] each) leave region `which`: tested at both ends
        and at points at most half a lattice step apart along each segment."""
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        a, b = np.broadcast_arrays(a, b)
        longest = float(np.abs(b - a).max(initial=0.0))
        n = max(1, int(np.ceil(longest / (self.step / 2))))
        t = (np.arange(n + 1) / n).reshape((-1,) + (1,) * (a.ndim - 1) + (1,))
        along = a[None] + t * (b - a)[None]                                     # [n + 1, ..., 2]
        return ~self.contains(along, which).all(axis=0)

    # ---- steps -----------------------------------------------------------------------------
    def step_field(self, goal_xy, tolerance: float = 0.0, free: np.ndarray | None = None) -> np.ndarray:
        """Minimum env steps from every lattice point to within `tolerance` of `goal_xy` (-1: unreachable).

        Breadth-first search over the 8-connected graph of free lattice points (scipy's csgraph; the
        graph of the whole mask is built once). `free` (a lattice mask) narrows where the path may go.
        A goal with no free point within `tolerance` starts from the free point nearest to it.
        """
        walkable = self.mask if free is None else free
        index, graph = self._graph if free is None else lattice_graph(walkable)
        goal_xy = np.asarray(goal_xy, dtype=np.float64)
        near = np.linalg.norm(self.points - goal_xy, axis=-1)
        sources = walkable & (near <= max(tolerance, self.step / 2))
        if not sources.any() and walkable.any():
            sources = walkable & (near == near[walkable].min())
        dist = np.full(walkable.shape, -1, dtype=np.int64)
        if sources.any():
            steps = csgraph.dijkstra(graph, directed=False, indices=index[sources], unweighted=True,
                                     min_only=True)
            dist[walkable] = np.where(np.isfinite(steps), steps, -1).astype(np.int64)
        return dist

    @cached_property
    def _graph(self) -> tuple[np.ndarray, sparse.csr_matrix]:
        return lattice_graph(self.mask)

    def fastest_path(self, start_xy, goal_xy, free: np.ndarray | None = None) -> np.ndarray | None:
        """A fewest-steps path `start_xy` -> `goal_xy` at top speed through the lattice mask `free`
        (default: all free space), [T, 2] with both ends, one env step apart; None if there is none.

        Descends the step field; among equally short moves it keeps the previous direction, so the
        path runs straight where it can."""
        start_xy = np.asarray(start_xy, dtype=np.float64)
        goal_xy = np.asarray(goal_xy, dtype=np.float64)
        free = self.mask if free is None else free
        here, there = self.index(start_xy), self.index(goal_xy)
        if not (self.on_lattice(here) and self.on_lattice(there)):
            return None
        free = free.copy()
        free[here] = free[there] = True
        pts = self.points
        dist = self.step_field(pts[there], free=free)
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

    def steps_from(self, goal_xy, points, tolerance: float = 0.0) -> np.ndarray:
        """Fewest env steps from each of `points` [N, 2] to within `tolerance` of `goal_xy` ([N]; -1:
        unreachable or off the lattice): one step field, read at the points."""
        field_ = self.step_field(goal_xy, tolerance)
        return self.read(field_, np.asarray(points, dtype=np.float64).reshape(-1, 2), outside=-1).astype(np.int64)

    def min_steps(self, start_xy, goal_xy, tolerance: float = 0.0) -> int:
        """Fewest env steps from `start_xy` to within `tolerance` of `goal_xy` at top speed; -1 if none."""
        index = self.index(start_xy)
        if not self.on_lattice(index):
            return -1
        key = (index, tuple(np.round(np.asarray(goal_xy, dtype=np.float64), 6)), tolerance)
        if key not in self._steps_cache:
            self._steps_cache[key] = int(self.step_field(goal_xy, tolerance)[index])
        return self._steps_cache[key]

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


@dataclass(frozen=True, eq=False)
class TravelDistance:
    """Distance to a target along free space, readable at any point: the top-speed step field in world
    units (steps x step), where a point outside free space (a plan frame hugging a wall) reads its
    nearest free lattice point plus the gap. Unreachable points read `inf`."""

    free: FreeSpace
    metres: np.ndarray          # [ny, nx] float32: distance of the nearest point with a value
    gap_to: np.ndarray          # [2, ny, nx]: that point's lattice index

    @classmethod
    def of(cls, free: FreeSpace, target_xy, tolerance: float = 0.0) -> "TravelDistance":
        steps = free.step_field(target_xy, tolerance)
        known = steps >= 0
        if not known.any():
            raise ValueError(f"no free point near {tuple(np.round(target_xy, 2))}")
        nearest = ndimage.distance_transform_edt(~known, return_distances=False, return_indices=True)
        metres = np.where(known, steps * free.step, np.inf)[nearest[0], nearest[1]].astype(np.float32)
        return cls(free, metres, nearest)

    def __call__(self, xy) -> np.ndarray:
        """Distances of points `xy` [..., 2] (points off the lattice read its edge)."""
        xy = np.asarray(xy, dtype=np.float64)
        ij = np.clip(self.free.indices(xy), 0, np.array(self.metres.shape) - 1)
        i, j = ij[..., 0], ij[..., 1]
        anchor = self.free.points[self.gap_to[0][i, j], self.gap_to[1][i, j]]
        return self.metres[i, j] + np.linalg.norm(xy - anchor, axis=-1)


def lattice_graph(mask: np.ndarray) -> tuple[np.ndarray, sparse.csr_matrix]:
    """The 8-connected graph of the True points of `mask`: each point's node number ([ny, nx], -1 off
    the mask) and the (undirected) adjacency matrix; one edge is one env step at top speed."""
    node = np.full(mask.shape, -1, dtype=np.int64)
    node[mask] = np.arange(int(mask.sum()))
    rows, cols = mask.shape
    a, b = [], []
    for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
        here = node[:rows - di, max(0, -dj):cols - max(0, dj)]
        there = node[di:, max(0, dj):cols + min(0, dj) or None]
        both = (here >= 0) & (there >= 0)
        a.append(here[both])
        b.append(there[both])
    a, b = np.concatenate(a), np.concatenate(b)
    n = int(mask.sum())
    return node, sparse.csr_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(n, n))


def _unpack(origin, step, shape, mask, safe, near) -> FreeSpace:
    """The `FreeSpace` that `FreeSpace.__reduce__` packed."""
    n = int(np.prod(shape))
    bits = lambda packed: np.unpackbits(packed, count=n).astype(bool).reshape(shape)  # noqa: E731
    return FreeSpace(origin, step, bits(mask), bits(safe), None if near is None else bits(near))
