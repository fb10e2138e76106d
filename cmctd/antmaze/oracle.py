"""The AntMaze planners that read the env's map (privileged: checks of the worlds, the controller, the
harness and the evaluator's step reference; never planners under the data-only rule).

- `oracle`: the maze's BFS cell path through cell centres (`cmctd.pointmaze.oracle.oracle_plan`), spaced at
  `ORACLE_PACE`, handed to the learned controller as a plan; a plan the ant does not finish is drawn
  again from where it stands while steps remain. 15 / 15 tasks with it shows the controller is a floor
  the planners can stand on.
- `expert`: the scripted expert itself (`cmctd.antmaze.expert`, no action noise) walking the maze; its
  steps are the evaluator's reference for executed steps (`reference_steps`).
- `GaitTracking`: the expert's gait walking a planner's route in the learned controller's place (the
  ceiling a perfect controller gives the planners: `benchmarks/ant_ceiling.py`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from cmctd.antmaze.episode import PACE, AntEpisode, SubgoalTracking
from cmctd.antmaze.expert import AntExpert
from cmctd.antmaze.gait import GAIT
from cmctd.planning.planner import Planner, Solution
from cmctd.pointmaze.oracle import oracle_plan

#: The oracle's cell path is drawn at the pace the ant walks plans at (at 0.12 the controller ran out of
#: the 1000 steps on 2 of 50 giant task runs).
ORACLE_PACE = PACE


class CellPathPlanner(Planner):
    """The BFS cell path as a plan of the ant's xy, tracked by the controller, redrawn until done."""

    name = "oracle"
    knowledge = None

    def solve(self, episode: AntEpisode, rng: np.random.Generator) -> Solution:
        follows = 0
        while not episode.done and not episode.flipped:
            episode.follow(oracle_plan(episode.world.geometry, episode.xy, episode.goal_xy, ORACLE_PACE))
            follows += 1
        return Solution({"follows": follows, "flipped": episode.flipped})


class ExpertTracking:
    """The expert walks to the goal; the plan it is handed is only drawn."""

    limit = None

    def __init__(self, episode: AntEpisode):
        self.episode = episode
        self.expert = AntExpert(episode.world, episode.query.goal_ij)

    def action(self) -> np.ndarray:
        return self.expert.act(self.episode.ob)

    def observe(self, ob: np.ndarray, terminated: bool) -> bool:
        self.episode.record(ob)
        return bool(terminated) or self.episode.flipped


class GaitTracking(SubgoalTracking):
    """A route walked as the learned controller walks it (the subgoal `SUBGOAL_STEPS` ahead of progress),
    by the data generator's gait heading for that subgoal instead: a controller as good as the expert."""

    def __init__(self, episode: AntEpisode, plan: np.ndarray):
        super().__init__(episode, plan)
        self.clock = 0

    def drive(self, subgoal_xy: np.ndarray, togo: int) -> np.ndarray:
        self.clock += 1
        return GAIT.toward(self.episode.ob, subgoal_xy - self.episode.ob[:2], self.clock)


class ExpertPlanner(Planner):
    """The noise-free scripted expert, steered by the BFS next cell (no plan, no controller)."""

    name = "expert"
    knowledge = None

    def solve(self, episode: AntEpisode, rng: np.random.Generator) -> Solution:
        path = oracle_plan(episode.world.geometry, episode.xy, episode.goal_xy, ORACLE_PACE)
        episode.follow(path, tracking=ExpertTracking(episode))
        return Solution({"flipped": episode.flipped})


def reference_steps(episode: AntEpisode) -> int:
    """The evaluator's reference for an episode's executed steps: the steps the noise-free expert takes
    from the same reset (query, seed, protocol) to the goal, in a fresh env (its limit if it fails);
    walked once per reset, whatever the planners compared on it."""
    return _expert_steps(episode.ant, episode.query, episode.max_steps, episode.noisy, episode.seed)


@lru_cache(maxsize=4096)
def _expert_steps(ant, query, max_steps: int, noisy: bool, seed: int) -> int:
    twin = AntEpisode(ant, query, None, max_steps=max_steps, noisy=noisy, seed=seed)
    try:
        ExpertPlanner().solve(twin, np.random.default_rng(0))
    finally:
        twin.close()
    return twin.steps
