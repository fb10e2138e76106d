"""One episode in a real MuJoCo env: the one loop every family's episode runs plans through.

Planners call `follow(plan)` once (open loop) or repeatedly (closed loop). The loop is shared; what
differs per family is a small hook: `track(plan)` returns a `Tracking`, which gives each env step's
action and reads what the step observed (recording the family's states and saying whether the plan is
done). Success is the env's own flag; the step limit is the episode's.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

MAX_EPISODE_STEPS = 1000
#: Follows in a row that may leave the agent where it was before a retry loop gives up: the next search
#: from the same spot asks the same question, but searches are stochastic, so one more is made (giant
#: Distributed at ε = 5, task 2 seed 1, got round a wall's corner on it), no more (task 4 seed 2's searches
#: from one corner stitched the same path each time; without a bound the loop searched on to the step limit).
TRIES_IN_PLACE = 2


@dataclass(frozen=True)
class FollowResult:
    """What one `Episode.follow` call did: env steps taken, whether the goal was reached, and whether it
    was the `TRIES_IN_PLACE`-th follow in a row that changed the perceived state by no more than the
    episode's `still` (`stuck`: a point at rest given a plan with no move takes steps and stays put, a
    point pinned in a wall's corner jitters by 1e-7; the retry loops end there rather than search the
    same state again)."""

    steps: int
    success: bool
    stuck: bool = False


class Tracking(Protocol):
    """How one plan is tracked: at most `limit` env steps (None: no limit of its own), an `action()` per
    step, and `observe(ob, terminated)` after it, which records the step and returns True when the plan
    is done."""

    limit: int | None

    def action(self) -> np.ndarray: ...

    def observe(self, ob: np.ndarray, terminated: bool) -> bool: ...


class Episode:
    """A running episode. A family's episode resets its env in `__init__` and sets `env`, `max_steps`,
    `states` (what the planner perceives, the last is where the agent is), `start_state` and `target`
    (the goal as the planner perceives it); the loop keeps `steps`, `success`, `plans` and `exec_time`.
    `still`: a follow that changes no number of the perceived state by more than this has not moved the
    agent (the PointMaze tracker's own stall threshold, in the state's units: maze units, metres)."""

    env = None
    still: float = 1e-3
    still_follows: int = 0             # follows in a row that left the agent where it was
    max_steps: int = MAX_EPISODE_STEPS
    steps: int = 0
    success: bool = False
    exec_time: float = 0.0
    states: list[np.ndarray]
    plans: list[np.ndarray]
    start_state: np.ndarray
    target: np.ndarray

    @property
    def steps_left(self) -> int:
        return self.max_steps - self.steps

    @property
    def done(self) -> bool:
        return self.success or self.steps >= self.max_steps

    def close(self) -> None:
        self.env.close()

    def track(self, plan: np.ndarray) -> Tracking:
        """The family's hook: how `plan` [T, D] is tracked from the current state."""
        raise NotImplementedError

    def follow(self, plan: np.ndarray, max_steps: int | None = None, tracking: Tracking | None = None,
               through_success: bool = False) -> FollowResult:
        """Track `plan` [T, D] from the current state for at most `max_steps` env steps. Stops at success,
        at the episode limit, at the tracking's own limit, or when the tracking says the plan is done.
        `tracking`: how the plan is tracked, if not by the family's `track` (a scripted expert driving
        along it). `through_success`: do not stop at success (an evaluator reading where the whole plan
        leaves things: the env's flag, and its termination, fire with a carried cube still 3 cm above its spot)."""
        t0 = time.perf_counter()
        before = np.array(self.states[-1])
        plan = np.asarray(plan, dtype=np.float64)
        self.plans.append(plan)
        tracking = tracking if tracking is not None else self.track(plan)
        budget = self.steps_left if max_steps is None else min(max_steps, self.steps_left)
        if tracking.limit is not None:
            budget = min(budget, tracking.limit)
        taken = 0
        while taken < budget and (through_success or not self.success):
            ob, _, terminated, _, info = self.env.step(tracking.action())
            taken += 1
            self.steps += 1
            self.success = bool(info.get("success", 0.0))
            if tracking.observe(ob, terminated and not through_success):
                break
        self.exec_time += time.perf_counter() - t0
        moved = float(np.abs(np.asarray(self.states[-1]) - before).max()) > self.still
        self.still_follows = 0 if moved else self.still_follows + 1
        return FollowResult(taken, self.success, self.still_follows >= TRIES_IN_PLACE)
