"""Paths at the speed limit: densifying polylines, and shortcutting plans.

Shortcutting: the composed plan's route, without its detours, at the agent's top speed.

Diffusion plans trained on noisy stitch data wander (the expert's actions carry N(0, 0.5²) noise), so a
plan that reaches the goal can take several times the physical minimum. Shortcutting keeps the plan's
route through the maze (the search's answer) and drops the wandering: from each kept waypoint it jumps to
the farthest later waypoint whose straight segment stays `clearance` away from every wall, then
re-times the polyline at the speed limit. This is the classical post-processing of sampled robot
paths; it never adds a point the plan did not visit, and `--no-shortcut` turns it off.
"""

from __future__ import annotations

import numpy as np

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


def shortcut(geometry: MazeGeometry, plan: np.ndarray, clearance: float = CLEARANCE) -> np.ndarray:
    """The shortcut of `plan` [T, 2] (first and last point kept), spaced at the speed limit."""
    plan = np.asarray(plan, dtype=np.float64)
    if len(plan) < 3:
        return densify(plan)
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
