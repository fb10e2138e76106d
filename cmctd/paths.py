"""Paths at the speed limit: densifying polylines, and shortcutting plans.

Shortcutting: the composed plan's route, without its detours, at the agent's top speed.

Diffusion plans trained on noisy stitch data wander (the expert's actions carry N(0, 0.5²) noise), so a
plan that reaches the goal can take several times the physical minimum. Shortcutting keeps the plan's
route through the maze (the search's answer: which corridors, which way round each wall) and drops the
wandering: it takes the fewest-steps path that stays inside the plan's corridor (every point within
`width` of a plan point) and `clearance` away from every wall. Steps are counted as the env moves,
up to STEP per axis at once, so the path runs diagonally where it can (a straight-line shortcut between
plan points does not: measured on the Preplan plans of 5 tasks x 2 seeds per maze, 1.16-1.17 x the
physical minimum for the straight-line version, 1.03-1.05 x for this one). It is the "corridor"
post-processing of sampled robot paths; a plan that leaves free space (no corridor joins its ends)
falls back to straight segments between plan points, and `--no-shortcut` turns shortcutting off.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from cmctd.maze import AGENT_RADIUS, STEP, MazeGeometry


def densify(waypoints: np.ndarray, step: float = STEP) -> np.ndarray:
    """Points along the polyline `waypoints` [K, 2], at most `step` apart per axis, ends included."""
    waypoints = np.asarray(waypoints, dtype=np.float64)
    out = [waypoints[:1]]
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        n = int(np.ceil(np.abs(b - a).max() / step - 1e-9))
        if n > 0:
            t = np.arange(1, n + 1)[:, None] / n
            out.append(a + t * (b - a))
    return np.concatenate(out)


#: Wall clearance a shortcut segment keeps: the agent's radius and a margin (the boxes are grown as
#: squares, so corners get more).
CLEARANCE = AGENT_RADIUS + 0.05


#: How far from the plan's own points the shortcut may go: across most of the corridor the plan travels
#: (2.5 wide for the agent's centre at 0.75 clearance), never through a wall (4 thick). 1.5 and 2.5 gave
#: the same executed steps on the 30 Preplan plans measured in the module docstring.
WIDTH = 1.5


def corridor(geometry: MazeGeometry, plan: np.ndarray, width: float = WIDTH,
             clearance: float = CLEARANCE) -> np.ndarray:
    """The lattice mask of points within `width` of a point of `plan` [T, 2] and `clearance` from walls."""
    clear = geometry.lattice_clearance
    visited = np.zeros(clear.shape, dtype=bool)
    index = geometry.lattice_indices(plan)
    inside = (index >= 0).all(axis=1) & (index < visited.shape).all(axis=1)
    visited[index[inside, 0], index[inside, 1]] = True
    near = ndimage.distance_transform_edt(~visited) * STEP <= width
    return near & (clear >= clearance)


def shortcut(geometry: MazeGeometry, plan: np.ndarray, clearance: float = CLEARANCE,
             width: float = WIDTH) -> np.ndarray:
    """The shortcut of `plan` [T, 2] (first and last point kept), one env step at top speed apart."""
    plan = np.asarray(plan, dtype=np.float64)
    if len(plan) < 3:
        return densify(plan)
    fastest = geometry.fastest_path(plan[0], plan[-1], corridor(geometry, plan, width, clearance))
    return fastest if fastest is not None else straight_shortcut(geometry, plan, clearance)


def straight_shortcut(geometry: MazeGeometry, plan: np.ndarray, clearance: float = CLEARANCE) -> np.ndarray:
    """From each kept point of `plan`, a straight segment to the farthest later point that keeps
    `clearance` from walls (a plan through a wall keeps that step), at the speed limit."""
    kept = [0]
    i = 0
    last = len(plan) - 1
    while i < last:
        ahead = np.arange(i + 1, last + 1)
        blocked = geometry.segment_hits_wall(plan[i], plan[ahead], margin=clearance)
        free = ahead[~blocked]
        j = int(free.max()) if len(free) else i + 1
        kept.append(j)
        i = j
    return densify(plan[kept])
