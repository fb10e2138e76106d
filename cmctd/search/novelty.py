"""Novelty: how much new ground a plan covers, the exploration rule of the authors' released C-MCTD code.

The paper's reward gives every plan that does not arrive 0, so a tree cannot tell a plan that explores
from one that waits in a dead end. The released code (ahn-ml/mctd) scores such a plan by its *novel
arclength*: the path length of its steps that land farther than a radius from every point the branch
has visited and from the plan's own points a little way back along it, so waiting, backtracking and
loops earn nothing and a dead end pays only the first time it is entered. A node's value is the sum of
its root path's scores, so a tree with a small UCT constant follows the branches that keep finding new
ground (`SearchSpec.progress == "novelty"`). Nothing here reads the world: only the branch's own plans.
"""

from __future__ import annotations

import numpy as np

#: Points nearer than this (world units) to a visited point are not new ground (the released code's 1.0).
RADIUS = 1.0
#: A plan's own points count as visited once they lie this far behind along its path (its 2.0).
RECENT = 2.0
#: The most one plan's novelty adds to its node's value (0.01 x (1 - exp(-length / SCALE))).
CAP = 0.01
SCALE = 10.0
#: Selection's UCT constant with novelty values (the released code's 0.01, on the scale of CAP).
UCT_C = 0.01


def novel_length(plans: np.ndarray, visited: np.ndarray, radius: float = RADIUS,
                 recent: float = RECENT) -> np.ndarray:
    """Path length [B] of the steps of plans [B, T, P] (positions, start first) that land at least `radius`
    from every point of `visited` [M, P] and from the plan's own points at least `recent` behind."""
    xy = np.asarray(plans, dtype=np.float64)
    seen = np.asarray(visited, dtype=np.float64).reshape(-1, xy.shape[-1])
    steps = np.linalg.norm(np.diff(xy, axis=1), axis=-1)                               # [B, T-1]
    along = np.concatenate([np.zeros((len(xy), 1)), np.cumsum(steps, axis=1)], axis=1)   # [B, T]
    to_seen = np.full(xy.shape[:2], np.inf)
    for chunk in np.array_split(seen, max(1, len(seen) // 256)):                        # [B, T, m] at a time
        to_seen = np.minimum(to_seen, np.linalg.norm(xy[:, :, None] - chunk[None, None], axis=-1).min(-1))
    own = np.linalg.norm(xy[:, :, None] - xy[:, None], axis=-1)                          # [B, T, T]
    behind = along[:, None, :] <= along[:, :, None] - recent
    to_own = np.where(behind, own, np.inf).min(axis=-1)
    novel = np.minimum(to_seen, to_own) >= radius
    return (steps * novel[:, 1:]).sum(axis=1)


def novelty_value(length: np.ndarray) -> np.ndarray:
    """A plan's score from its novel arclength: rising with new ground, saturating below `CAP`."""
    return CAP * (1.0 - np.exp(-np.asarray(length, dtype=np.float64) / SCALE))
