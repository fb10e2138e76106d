"""Free space and the speed limit, estimated from an offline dataset alone (the `data` knowledge).

Speed: the per-axis displacement between consecutive observations of an episode, at a high quantile
(PointMaze's stitch data shows 0.2: the expert's clipped actions move the agent 0.2 per axis per step).
Free space: every lattice point (one top-speed step apart, so breadth-first search over it counts env
steps) that a dataset position rounds to is free; a morphological closing of radius CLOSE_RADIUS fills
the pinholes between visited points. A closing fills gaps narrower than twice its radius, so a radius
far below the free-space gap a wall leaves (PointMaze: 4 + 2 x 0.7 = 5.4 between the agent centres on
either side of a wall) can never join the two sides. Trajectory successors stay inside (consecutive
positions are at most one lattice step apart), so the graph of dataset states and this mask agree.
A plan frame counts as plausible within PLAN_TOLERANCE of a visited point (`FreeSpace.near`): the data
only approach walls as near as the expert's noise took them, and a plan's centre line may cut a corner
a little closer (measured with one Online Composer tree, seeds 0 / 1, expansions to reach the goal,
budget 500: large task 2: tolerance 0 500 (failed) / 146, 0.6 62 / 26, 1.0 48 / 8, the exact map test,
which lets the centre line touch a wall, 44 / 28; giant task 3: 0.6 210 / 500 (failed), 1.0 302 / 60,
map 351 / 207; Online Composer on giant tasks 1, 3, 4 x seeds 0-9: 15 / 30 at 0.6, 25 / 30 at 1.0,
hence 1.0). 1.0 stays far below half the 5.4 a wall leaves between the two sides' free space, so no
wall becomes passable.
The estimate never sees the env's map: `tests/test_knowledge.py` compares it with the map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from cmctd.errors import UserError
from cmctd.pointmaze.free_space import FreeSpace

#: Quantile of the per-axis per-step displacement taken as the speed limit.
SPEED_QUANTILE = 0.999
#: Radius of the closing (world units): fills pinholes between visited lattice points.
CLOSE_RADIUS = 0.4
#: How far (world units) beyond a visited point a plan's frame still counts as plausible.
PLAN_TOLERANCE = 1.0
#: Lattice points of free margin around the visited positions' bounding box.
PAD = 3
#: The smallest dataset the estimate accepts.
MIN_EPISODES = 100
#: Share of the visited points the largest connected region must hold: a sparse dataset leaves islands.
MIN_CONNECTED = 0.995


@dataclass(frozen=True)
class OccupancyEstimate:
    """The estimate and the facts it was made from."""

    free: FreeSpace
    speed: float
    episodes: int
    transitions: int
    visited_points: int
    free_points: int


def safe_part(mask: np.ndarray) -> np.ndarray:
    """The points of `mask` whose 8 neighbours are in it too (where a shortcut may run)."""
    return ndimage.binary_erosion(mask, np.ones((3, 3), dtype=bool), border_value=0)


def disk(radius: float, step: float) -> np.ndarray:
    """A lattice disk of `radius` world units."""
    r = int(round(radius / step))
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    return xx ** 2 + yy ** 2 <= r * r


def free_space(origin, step: float, mask: np.ndarray) -> FreeSpace:
    """The data estimate's free space of `mask`: its safe part for shortcuts and its `near` region
    (grown by PLAN_TOLERANCE) for plan plausibility."""
    near = ndimage.binary_dilation(mask, disk(PLAN_TOLERANCE, step))
    return FreeSpace(np.asarray(origin, dtype=np.float64), float(step), mask, safe_part(mask), near)


def estimate(episodes: np.ndarray, speed: float | None = None, min_connected: float = MIN_CONNECTED) -> OccupancyEstimate:
    """The occupancy estimate of position episodes [E, T, 2] (`speed`: the speed limit, if the caller
    estimated it otherwise; default the SPEED_QUANTILE of the per-step moves; `min_connected`: the share
    of visited points the largest region must hold, else the data is too sparse)."""
    episodes = np.asarray(episodes, dtype=np.float64)
    if episodes.ndim != 3 or episodes.shape[-1] != 2:
        raise UserError(f"positions must be episodes [E, T, 2], got shape {episodes.shape}")
    e, t, _ = episodes.shape
    if e < MIN_EPISODES or t < 2:
        raise UserError(f"the dataset has {e} episodes of {t} steps; estimating free space needs at least "
                        f"{MIN_EPISODES} episodes (generate more with `cmctd-cluster dataset --episodes N`)")
    if speed is None:
        speed = float(np.quantile(np.abs(np.diff(episodes, axis=1)).reshape(-1), SPEED_QUANTILE))
    if not speed > 0:
        raise UserError("the dataset's positions never move; cannot estimate a speed limit or free space")
    pos = episodes.reshape(-1, 2)
    origin = (np.floor(pos.min(axis=0) / speed) - PAD) * speed
    shape = (np.ceil((pos.max(axis=0) - origin) / speed).astype(int) + PAD + 1)[::-1]
    lattice = FreeSpace(origin, speed, np.zeros(shape, dtype=bool), np.zeros(shape, dtype=bool))
    ij = lattice.indices(pos)
    visited = np.zeros(shape, dtype=bool)
    visited[ij[:, 0], ij[:, 1]] = True
    r = int(round(CLOSE_RADIUS / speed))
    if r > 0:
        padded = np.pad(visited, r + 1)
        mask = ndimage.binary_closing(padded, disk(CLOSE_RADIUS, speed))[r + 1:-r - 1, r + 1:-r - 1] | visited
    else:
        mask = visited
    labels, n = ndimage.label(mask, np.ones((3, 3), dtype=bool))
    sizes = np.bincount(labels[visited], minlength=n + 1)[1:]
    if sizes.max() < min_connected * visited.sum():
        raise UserError(f"the dataset is too sparse to estimate free space: its {visited.sum()} visited lattice "
                        f"points form {n} separate regions (the largest holds {sizes.max() / visited.sum():.1%}); "
                        f"generate more episodes with `cmctd-cluster dataset --episodes N`")
    mask = labels == (1 + int(np.argmax(sizes)))
    free = free_space(origin, speed, mask)
    return OccupancyEstimate(free, speed, e, e * (t - 1), int(visited.sum()), int(mask.sum()))


def compare_with_map(world, free: FreeSpace) -> dict:
    """The evaluator's check of an estimate: its free points against the env map's free lattice (reads
    the map: never a planner's input)."""
    truth = world.geometry
    pts = free.points.reshape(-1, 2)
    est = free.mask.reshape(-1)
    clearance = truth.wall_clearance(pts)
    real = clearance >= truth.radius
    return {"map_free_points": int(truth.free_space.mask.sum()),
            "estimated_free_in_map_free": int((est & real).sum()),
            "estimated_free_off_map_free": int((est & ~real).sum()),
            "estimated_free_in_walls": int((est & (clearance <= 0)).sum()),
            "min_wall_clearance_of_estimate": round(float(clearance[est].min()), 3),
            "map_free_missed": int((~est & real).sum())}
