"""Waypoint-tracking controller: turns a planned xy trajectory into PointMaze actions.

The env moves the agent by `0.2 * action` and does not clip, so a proportional rule with gain
1 / 0.2 = 5 reaches the next waypoint in one step whenever it is within the speed limit (deadbeat), and
the clip to [-1, 1] keeps it physical otherwise. Progress along the plan is the nearest waypoint in a
short window ahead, so a plan spaced faster than the agent can move is followed late, never skipped.
A plan that hugs a wall closer than the agent's radius would pin the agent against the wall; when the
agent stops moving before the plan's end, the tracker aims further ahead, so it slides along.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GAIN = 5.0


@dataclass
class WaypointTracker:
    """Tracks `plan` [T, 2]; `index` is the waypoint reached so far."""

    plan: np.ndarray
    window: int = 8
    index: int = 0
    _stalled: int = field(default=0, repr=False)
    _blocked: int = field(default=0, repr=False)
    _last: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.plan = np.asarray(self.plan, dtype=np.float64).reshape(-1, 2)
        if len(self.plan) == 0:
            raise ValueError("cannot track an empty plan")

    def act(self, xy: np.ndarray) -> np.ndarray:
        """The action toward the waypoint after the one nearest to `xy`."""
        if self._last is not None and np.abs(xy - self._last).max() < 0.01 and self.index < len(self.plan) - 2:
            self._blocked += 1
        else:
            self._blocked = 0
        self._last = np.array(xy, dtype=np.float64)
        ahead = self.plan[self.index: self.index + self.window]
        self.index += int(np.argmin(np.linalg.norm(ahead - xy, axis=-1)))
        if self._blocked >= 2:  # pinned against a wall: skip ahead along the plan
            self.index = min(self.index + self._blocked, len(self.plan) - 1)
        target = self.plan[min(self.index + 1, len(self.plan) - 1)]
        return np.clip(GAIN * (target - xy), -1.0, 1.0)

    def finished(self, xy: np.ndarray, moved: float) -> bool:
        """True once the last waypoint is reached, or the agent has stopped moving at the plan's end."""
        if self.index < len(self.plan) - 2:
            return False
        if np.linalg.norm(self.plan[-1] - xy) < 1e-3:
            return True
        self._stalled = self._stalled + 1 if moved < 1e-3 else 0
        return self._stalled >= 5
