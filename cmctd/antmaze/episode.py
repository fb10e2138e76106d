"""One AntMaze episode: reset to a query, plans of the ant's xy tracked by the learned controller.

The paper's protocol by default (start and goal noise removed, 1000 steps, success = the env's own flag,
within 0.5 of the goal); `noisy=True` keeps OGBench's noisy start and goal, drawn from a seeded generator.
A plan is a route of the ant's xy, walked at the ant's pace (`PACE`) whatever pace it was made at, and on
to the goal when it ends within a search's arrival radius of it. The controller drives toward the route's
point `SUBGOAL_STEPS` (10) ahead of the ant's progress along it (the nearest plan point in a short window ahead of the
last one), to be there in that many steps; after the plan's end it drives toward its last point for up
to `SETTLE_STEPS`. Progress, not the clock: with a subgoal 10 steps ahead of the clock (as the cube
worlds track), an ant that fell behind aimed ever further ahead, cut corners into walls and stuck
there (held-out 200-step medium paths: 45 / 50 tracked by the clock; docs/antmaze.md).
"""

from __future__ import annotations

import numpy as np

from cmctd.antmaze.world import AntWorld, flipped
from cmctd.planning.episode import MAX_EPISODE_STEPS, Episode
from cmctd.planning.goal_controller import GoalController, subgoal
from cmctd.pointmaze.episode import MazePositions, start_episode
from cmctd.pointmaze.paths import resample
from cmctd.pointmaze.world import Query
from cmctd.search.knowledge import GOAL_TOLERANCE

SUBGOAL_STEPS = 10
SETTLE_STEPS = 20
#: Metres per env step at which the controller follows a plan's route: the expert's speed (1.40 m/s; the
#: data's mean is 1.30-1.41). Plans come at the pace of whoever made them (a diffusion plan at the data's,
#: a shortcut at the speed limit per axis, the oracle's cell path); the ant walks them at its own. Medium,
#: Online and Preplan, tasks 1-5 x seeds 0-2: 0.13 gave 1.18 / 1.21 x the expert's steps (summed), 0.14
#: 1.13 / 1.20 with every run solved, 0.15 1.15 / 1.22 with one Online run lost (docs/antmaze.md).
PACE = 0.14
#: A plan that ends this close to the goal the episode perceives (the searches' arrival radius) is walked
#: on to the goal itself and through it, `SUBGOAL_STEPS` steps further the way it came: the env's success
#: radius (0.5) is tighter than a search's arrival, and an ant told to stop on the goal point circles
#: round it (medium, 10 Online runs: up to 36 searches and 3.9x the expert's steps at the goal) where one
#: walking through it passes within the radius.
ARRIVAL = GOAL_TOLERANCE
#: The farthest subgoal the controller is shown (metres): about the 90th percentile of the navigate data's
#: 10-step displacements (medium: 1.51; median 1.00). A farther one, from an ant that lost its plan,
#: is an offset the controller never saw in training: it is drawn in along the same direction.
REACH = 1.5


def through(route: np.ndarray, goal: np.ndarray, beyond: float) -> np.ndarray:
    """`route` [T, 2] on to `goal` and `beyond` past it, the way the route last came."""
    heading = goal - route[max(0, len(route) - 1 - SUBGOAL_STEPS)]
    if np.linalg.norm(heading) < 1e-6:
        return np.vstack([route, goal[None]])
    return np.vstack([route, goal[None], (goal + beyond * heading / np.linalg.norm(heading))[None]])


class AntEpisode(MazePositions, Episode):
    """A running ant episode; its states are the ant's xy (`path`); `world` is the maze (map, tasks: the
    evaluator's and the pictures'), `ant` the ant world, `ob` the last full observation; `tracking`: how
    a plan's route is walked (the learned controller's `SubgoalTracking`; a benchmark swaps in the
    expert's gait, `cmctd.antmaze.oracle.GaitTracking`)."""

    def __init__(self, ant: AntWorld, query: Query, controller: GoalController | None, *,
                 max_steps: int = MAX_EPISODE_STEPS, noisy: bool = False, seed: int = 0):
        self.ant, self.world, self.query, self.controller = ant, ant.world, query, controller
        self.max_steps, self.noisy, self.seed = max_steps, noisy, seed
        self.env, ob, _ = start_episode(ant, query, seed, max_steps, noisy)
        self.ob = np.asarray(ob, dtype=np.float64)
        self.start_xy = self.ob[:2].copy()
        self.goal_xy = np.array(self.env.unwrapped.cur_goal_xy, dtype=np.float64)
        self.path: list[np.ndarray] = [self.start_xy.copy()]
        self.plans: list[np.ndarray] = []
        self.flipped = False
        self.tracking: type[SubgoalTracking] = SubgoalTracking

    def restore(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Put the ant in a recorded state (the evaluator's judge: a held-out dataset state), with the env's
        goal moved out of reach so that no success flag ends what is tracked from there."""
        u = self.env.unwrapped
        u.set_state(np.asarray(qpos, dtype=np.float64), np.asarray(qvel, dtype=np.float64))
        self.goal_xy = np.array([1e6, 1e6])
        u.set_goal(goal_xy=self.goal_xy)
        self.ob = np.asarray(u.get_ob(), dtype=np.float64)
        self.path, self.flipped = [self.ob[:2].copy()], False

    def record(self, ob: np.ndarray) -> None:
        """One env step's observation: the path, and whether the ant has flipped."""
        self.ob = np.asarray(ob, dtype=np.float64)
        self.path.append(self.ob[:2].copy())
        self.flipped = self.flipped or bool(flipped(self.ob))

    def track(self, plan: np.ndarray) -> "SubgoalTracking":
        """The plan's route at `PACE` from where the ant stands, walked on to the goal when it ends within
        `ARRIVAL` of it, tracked by the controller."""
        if self.controller is None:
            raise ValueError("this episode has no controller to track plans with")
        route = np.asarray(plan, dtype=np.float64).reshape(-1, 2)
        if np.linalg.norm(route[-1] - self.target) <= ARRIVAL:
            route = through(route, self.target, SUBGOAL_STEPS * PACE)
        return self.tracking(self, resample(route, PACE))


class SubgoalTracking:
    """The controller toward the planned xy `SUBGOAL_STEPS` ahead of the ant's progress (`index`: the
    plan point it has reached); done `SETTLE_STEPS` after the plan's end, once it has reached the plan's
    end within the success radius, or when the ant flips."""

    #: How far ahead of the last reached plan point the nearest one is looked for.
    WINDOW = 2 * SUBGOAL_STEPS

    def __init__(self, episode: AntEpisode, plan: np.ndarray):
        self.episode, self.plan = episode, np.asarray(plan, dtype=np.float64).reshape(-1, 2)
        self.limit = len(self.plan) - 1 + SETTLE_STEPS
        self.index = 0

    def action(self) -> np.ndarray:
        ep = self.episode
        ahead = self.plan[self.index: self.index + self.WINDOW]
        self.index += int(np.argmin(np.linalg.norm(ahead - ep.ob[:2], axis=-1)))
        target, togo = subgoal(self.index, len(self.plan), SUBGOAL_STEPS)
        return self.drive(self.plan[target], togo)

    def drive(self, subgoal_xy: np.ndarray, togo: int) -> np.ndarray:
        """The action toward `subgoal_xy`, to be there in `togo` steps: the learned controller's."""
        ep = self.episode
        offset = subgoal_xy - ep.ob[:2]
        goal = ep.ob[:2] + offset * min(1.0, REACH / (float(np.linalg.norm(offset)) + 1e-9))
        return np.clip(ep.controller.act(ep.ob[None], goal[None], togo)[0], -1.0, 1.0)

    def observe(self, ob: np.ndarray, terminated: bool) -> bool:
        ep = self.episode
        ep.record(ob)
        at_end = (self.index >= len(self.plan) - 1 - SUBGOAL_STEPS
                  and np.linalg.norm(ep.path[-1] - self.plan[-1]) <= ep.world.goal_tolerance)
        return bool(terminated) or at_end or ep.flipped
