"""One cube task in the real MuJoCo env: reset to OGBench's evaluation task, follow plans of planned
states with the learned controller, record what happened.

The planner is given what goal-conditioned RL gives an agent: the start observation and the goal
observation (`info["goal"]`, whose cube positions are the target). Success is the env's own flag (every
cube within 0.04 m of its goal). Step limits follow the reference evaluation: 200 / 500 / 1000 / 1000 for
one to four cubes.
"""

from __future__ import annotations


import numpy as np

from cmctd.cube.world import CubeWorld, quiet_reset
from cmctd.cube.controller import CubeController, subgoal
from cmctd.errors import UserError
from cmctd.planning.episode import Episode

STEP_LIMITS = {1: 200, 2: 500, 3: 1000, 4: 1000}
TASKS = 5
#: Env steps the controller gets per subgoal (the subgoal is the planned state this far ahead).
SUBGOAL_STEPS = 10
#: After a plan's last state, steps spent holding it (the cube may still be settling into place).
SETTLE_STEPS = 20


def check_tasks(tasks: list[int]) -> list[int]:
    """`tasks` if every one is an OGBench evaluation task (1-5), else a `UserError` naming the range."""
    if any(not 1 <= t <= TASKS for t in tasks):
        raise UserError(f"cube tasks are 1-{TASKS}, got {','.join(map(str, tasks))}")
    return list(tasks)


class CubeEpisode(Episode):
    """A running cube episode; its states are the planned states (`CubeWorld.plan_states`) of what the
    env observed; plans [T, state_dim] are tracked by the learned controller (`SubgoalTracking`)."""

    def __init__(self, world: CubeWorld, task_id: int, controller: CubeController, *, max_steps: int | None = None,
                 seed: int = 0):
        check_tasks([task_id])
        self.world = world
        self.task_id = task_id
        self.controller = controller
        self.max_steps = max_steps or STEP_LIMITS[world.cubes]
        self.env = world.make_env(max_episode_steps=self.max_steps + 1)
        ob, info = quiet_reset(self.env, seed=seed, options=dict(task_id=task_id))
        self.ob = ob
        self.goal_cubes = world.cube_positions(info["goal"])                  # [cubes, 3] from the goal image
        self.start_state = world.plan_states(ob)
        self.target = self.goal_cubes.reshape(-1)
        self.states: list[np.ndarray] = [self.start_state.copy()]
        self.plans: list[np.ndarray] = []

    def track(self, plan: np.ndarray) -> "SubgoalTracking":
        return SubgoalTracking(self, plan)


class SubgoalTracking:
    """At env step k of the plan the controller drives toward the planned state `SUBGOAL_STEPS` ahead,
    to be there in that many steps (the last one once the plan runs out, in the steps the plan has left;
    then for `SETTLE_STEPS` more steps, in one). Done after the plan, or when the env terminates."""

    def __init__(self, episode: CubeEpisode, plan: np.ndarray):
        self.episode, self.plan = episode, plan
        self.limit = len(plan) - 1 + SETTLE_STEPS
        self.taken = 0

    def action(self) -> np.ndarray:
        ep = self.episode
        ahead, togo = subgoal(self.taken, len(self.plan), SUBGOAL_STEPS)
        return np.clip(ep.controller.act(ep.ob[None], self.plan[ahead][None], togo)[0], -1.0, 1.0)

    def observe(self, ob: np.ndarray, terminated: bool) -> bool:
        ep = self.episode
        ep.ob = ob
        ep.states.append(ep.world.plan_states(ob))
        self.taken += 1
        return bool(terminated)
