"""Paths at the speed limit: densifying polylines, and shortcutting plans.

Shortcutting: the composed plan's route, without its detours, at the agent's top speed.

Diffusion plans trained on noisy stitch data wander (the expert's actions carry N(0, 0.5²) noise), so a
plan that reaches the goal can take several times the physical minimum. Shortcutting keeps the plan's
route through the maze (the search's answer: which corridors, which way round each wall) and drops the
wandering: it takes the fewest-steps path that stays inside the plan's corridor (every point within
`width` of a plan point) and inside the known free space's `safe` part (`cmctd.pointmaze.free_space`: estimated
from the dataset by default). Steps are counted as the env moves, up to the speed limit per axis at
once, so the path runs diagonally where it can (a straight-line shortcut between plan points does not:
measured on the Preplan plans of 5 tasks x 2 seeds per maze, 1.16-1.17 x the physical minimum for the
straight-line version, 1.03-1.05 x for this one). It is the "corridor" post-processing of sampled robot
paths; a plan that leaves free space (no corridor joins its ends) falls back to straight segments
between plan points, and `--no-shortcut` turns shortcutting off.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from cmctd.pointmaze.free_space import FreeSpace


def densify(waypoints: np.ndarray, step: float) -> np.ndarray:
    """Points along the polyline `waypoints` [K, 2], at most `step` apart per axis, ends included."""
    waypoints = np.asarray(waypoints, dtype=np.float64)
    out = [waypoints[:1]]
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        n = int(np.ceil(np.abs(b - a).max() / step - 1e-9))
        if n > 0:
            t = np.arange(1, n + 1)[:, None] / n
            out.append(a + t * (b - a))
    return np.concatenate(out)


def resample(path: np.ndarray, spacing: float) -> np.ndarray:
    """Points along the polyline `path` [T, D] every `spacing` of its length, its ends kept: the same
    route at another pace."""
    path = np.asarray(path, dtype=np.float64)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=-1))]
    if len(path) < 2 or arc[-1] <= 0:
        return path[-1:].copy()
    at = np.r_[np.arange(0.0, arc[-1], spacing), arc[-1]]
    return np.stack([np.interp(at, arc, path[:, d]) for d in range(path.shape[1])], axis=-1)


#: How far from the plan's own points the shortcut may go: across most of the corridor the plan travels
#: (2.5 wide for the agent's centre at 0.75 clearance), never through a wall (4 thick). 1.5 and 2.5 gave
#: the same executed steps on the 30 Preplan plans measured in the module docstring.
WIDTH = 1.5


def corridor(free: FreeSpace, plan: np.ndarray, width: float = WIDTH) -> np.ndarray:
    """The lattice mask of safe free points within `width` of a point of `plan` [T, 2]."""
    return (_plan_distance(free, plan) <= width) & free.safe


def _plan_distance(free: FreeSpace, plan: np.ndarray) -> np.ndarray:
    """Each lattice point's distance to the nearest point of `plan` [T, 2]."""
    visited = np.zeros(free.shape, dtype=bool)
    index = free.indices(plan)
    inside = (index >= 0).all(axis=1) & (index < visited.shape).all(axis=1)
    visited[index[inside, 0], index[inside, 1]] = True
    return ndimage.distance_transform_edt(~visited) * free.step


def shortcut(free: FreeSpace, plan: np.ndarray, width: float = WIDTH, clearance: float = 0.0) -> np.ndarray:
    """The shortcut of `plan` [T, 2] (first and last point kept), one env step at top speed apart.
    `clearance`: how much farther from the edge of the safe free space the path keeps (an agent wider than
    the data's spread of positions, the ant, cannot cut corners as tight as a point), where the corridor
    still joins the plan's ends that far in; else at the safe part's own edge. The corridor kept clear is
    `2 * clearance` wider, so that as much of it is left to straighten the plan in (the ant, medium, one
    stitched Distributed plan: a 1.5-wide corridor left three kinks in it, 33.9 m and 612 degrees of
    turning against 31.8 m and 282 at 2.5)."""
    plan = np.asarray(plan, dtype=np.float64)
    if len(plan) < 3:
        return densify(plan, free.step)
    distance = _plan_distance(free, plan)
    inside = (distance <= width) & free.safe
    masks = (inside,)
    if clearance > 0:
        kept = (distance <= width + 2 * clearance) & free.safe & _kept_clear(free.safe, free.step, clearance)
        masks = (kept, inside)
    for mask in masks:
        fastest = free.fastest_path(plan[0], plan[-1], mask)
        if fastest is not None:
            return fastest
    return straight_shortcut(free, plan)


def _kept_clear(mask: np.ndarray, step: float, clearance: float) -> np.ndarray:
    """The points of `mask` at least `clearance` inside it (whole lattice steps)."""
    return ndimage.binary_erosion(mask, np.ones((3, 3), dtype=bool), iterations=max(1, int(round(clearance / step))),
                                  border_value=0)


def straight_shortcut(free: FreeSpace, plan: np.ndarray) -> np.ndarray:
    """From each kept point of `plan`, a straight segment to the farthest later point that stays in safe
    free space (a plan leaving free space keeps that step), at the speed limit."""
    plan = np.asarray(plan, dtype=np.float64)
    kept = [0]
    i = 0
    last = len(plan) - 1
    while i < last:
        ahead = np.arange(i + 1, last + 1)
        blocked = free.segments_leave(plan[i], plan[ahead], "safe")
        ok = ahead[~blocked]
        j = int(ok.max()) if len(ok) else i + 1
        kept.append(j)
        i = j
    return densify(plan[kept], free.step)
