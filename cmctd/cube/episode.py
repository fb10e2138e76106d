"""One cube task in the real MuJoCo env: reset to OGBench's evaluation task, follow plans of planned
states with the learned controller, record what happened.

The planner is given what goal-conditioned RL gives an agent: the start observation and the goal
observation (`info["goal"]`, whose cube positions are the target). Success is the env's own flag (every
cube within 0.04 m of its goal). Step limits follow the reference evaluation: 200 / 500 / 1000 / 1000 for
one to four cubes.
"""

from __future__ import annotations


import numpy as np

from cmctd.cube.reward import CUBE_SIZE, TABLE_Z
from cmctd.cube.moves import GRIPPING
from cmctd.cube.world import ACTION_GRIP, STATE_GRIP, CubeWorld, quiet_reset
from cmctd.planning.goal_controller import GoalController, subgoal
from cmctd.errors import UserError
from cmctd.planning.episode import Episode

STEP_LIMITS = {1: 200, 2: 500, 3: 1000, 4: 1000}
TASKS = 5
#: Env steps the controller gets per subgoal (the subgoal is the planned state this far ahead).
SUBGOAL_STEPS = 10
#: After a plan's last state, steps spent holding it (the cube may still be settling into place).
SETTLE_STEPS = 20
#: A cube is lost (a failed grasp, a drop) when for `LOST_STEPS` steps in a row the plan carries it (it moves
#: faster than `CARRIED` per step there) while the real cube is over `HELD` metres from the real gripper:
#: the plan is abandoned, so that the planner plans again from the real state. (A cube's distance to
#: where the plan has it at the same step is no test: the controller trails a fast carry by up to 7 cm.)
LOST_STEPS = 10
CARRIED = 0.003
HELD = 0.04
#: A cube is misplaced when the plan leaves it where it is for the rest of the plan, the real cube rests
#: (moves under `CARRIED` per step) and is over `MISPLACED` metres from the planned spot, for `LOST_STEPS`
#: steps in a row: a placement that landed off its spot (a cube that fell off a stack, one 1.5 cm off the
#: cube the next must go on) or a cube the arm knocked. The rest of the plan assumed it was right, so
#: the plan is abandoned too.
MISPLACED = 0.01
#: Where the plan's gripper at the subgoal is open wider than the real one by over `REOPEN` (of the
#: opening's 0-1 range), the gripper is commanded straight to the plan's opening: a grasp that closed on
#: nothing is opened again (the play data hardly ever opens a closed gripper, so the learned controller
#: does not).
REOPEN = 0.2
#: Gripper events: where the plan's gripper opening changes by over `GRIP_EVENT` a step (a grasp begins
#: closing, a release begins opening). The subgoal does not reach past the next event until the effector
#: is within `ARRIVE` metres of the planned one there, and the plan waits there for at most `WAIT` steps:
#: the controller, shown a subgoal whose gripper is already open, opens it early (traced: a cube carried
#: onto a stack let go 4 cm above its spot, bounced off and fell to the table).
GRIP_EVENT = 0.02
ARRIVE = 0.01
WAIT = 30
#: A carried cube is aimed, not the effector: where a cube is within `HELD` of the effector with the
#: gripper at least `GRIPPING` (the move planner's) closed both in the plan's frame and in the real
#: state, the effector's target is shifted by how differently the real gripper holds it (traced: the
#: real grip holds a cube up to 2.8 cm off the fingers' centre, the plan holds it at the centre, and the
#: cube was put down that far off its spot).


def check_tasks(tasks: list[int]) -> list[int]:
    """`tasks` if every one is an OGBench evaluation task (1-5), else a `UserError` naming the range."""
    if any(not 1 <= t <= TASKS for t in tasks):
        raise UserError(f"cube tasks are 1-{TASKS}, got {','.join(map(str, tasks))}")
    return list(tasks)


class CubeEpisode(Episode):
    """A running cube episode; its states are the planned states (`CubeWorld.plan_states`) of what the
    env observed; plans [T, state_dim] are tracked by the learned controller (`SubgoalTracking`)."""

    def __init__(self, world: CubeWorld, task_id: int, controller: GoalController, *, max_steps: int | None = None,
                 seed: int = 0, stack_controller: GoalController | None = None, gripper_rules: bool = True):
        check_tasks([task_id])
        self.world = world
        self.task_id = task_id
        self.controller = controller
        self.stack_controller = stack_controller      # a one-cube controller's moves from or onto a stack
        self.gripper_rules = gripper_rules            # `ARRIVE` / `WAIT`, `REOPEN` and the aim (off: the ablation)
        self.max_steps = max_steps or STEP_LIMITS[world.cubes]
        self.env = world.make_env(max_episode_steps=self.max_steps + 1)
        ob, info = quiet_reset(self.env, seed=seed, options=dict(task_id=task_id))
        self.ob = ob
        # [cubes, 3] from the goal image, to the micrometre: OGBench settles the goal scene with two steps of
        # an unseeded random action, which moves its cubes by ~1e-17 m from run to run (and, through the
        # search, the plans: a seed would not give the same plan twice)
        self.goal_cubes = np.round(world.cube_positions(info["goal"]), 6)
        self.start_state = world.plan_states(ob)
        self.target = self.goal_cubes.reshape(-1)
        self.states: list[np.ndarray] = [self.start_state.copy()]
        self.plans: list[np.ndarray] = []
        self.off_plan = 0                   # plans abandoned: a carried cube lost, or a cube left off its spot
        self.stop_misplaced = True

    def track(self, plan: np.ndarray) -> "SubgoalTracking":
        return SubgoalTracking(self, plan)


def stack_moves(cubes: np.ndarray, active: np.ndarray) -> np.ndarray:
    """[T]: whether the arm's work at each frame of a plan (cubes [T, n, 3]; `active` [T], the cube it works
    on, `CubeWorld.active_cubes`) takes that cube from or onto another cube: the cube rests above the
    table where the run of frames on it begins or where it comes to rest after it (where the next run
    on it begins, else at the plan's end: a run may end before the cube is let go)."""
    out = np.zeros(len(active), dtype=bool)
    runs, first = [], 0
    for last in range(len(active)):
        if last + 1 == len(active) or active[last + 1] != active[first]:
            runs.append((first, last))
            first = last + 1
    for k, (first, last) in enumerate(runs):
        i = int(active[first])
        rest = next((a for a, _ in runs[k + 1:] if active[a] == i), len(active) - 1)
        out[first: last + 1] = max(cubes[first, i, 2], cubes[rest, i, 2]) > TABLE_Z + CUBE_SIZE / 2
    return out


class SubgoalTracking:
    """At frame k of the plan the controller drives toward the planned state `SUBGOAL_STEPS` ahead,
    to be there in that many steps (the last one once the plan runs out, in the steps the plan has left;
    then for `SETTLE_STEPS` more steps, in one). Done after the plan, when the env terminates, or when a
    cube the plan carries is lost or one it has put down is misplaced (`LOST_STEPS`, `MISPLACED`: what is
    left of the plan no longer fits; `episode.stop_misplaced` False keeps following after a misplacement,
    as a benchmark that has no planner to plan again does). Two rules on the gripper: the subgoal stops
    at the next grasp or release until the effector is there (the frame waits, `ARRIVE`, `WAIT`), and a
    gripper closed where the plan has it open is opened (`REOPEN`). A controller of fewer cubes than the world's
    runs cube-wise (`CubeWorld.cube_view`: the cube worked on, and its nearest neighbour); with
    the episode's `stack_controller`, the moves from or onto a stack (`stack_moves`) run on it.)"""

    def __init__(self, episode: CubeEpisode, plan: np.ndarray):
        self.episode, self.plan = episode, plan
        self.limit = len(plan) - 1 + SETTLE_STEPS
        self.frame = 0                        # the plan's frame the tracking is at (held at a gripper event)
        change = np.r_[np.abs(np.diff(plan[:, STATE_GRIP])) > GRIP_EVENT, False]
        self.events = np.flatnonzero(change & ~np.r_[False, change[:-1]])      # the first frame of each change
        self.waited = np.zeros(len(self.events), dtype=int)
        self.wait = WAIT if episode.gripper_rules else 0
        self.limit += self.wait * len(self.events)
        world = episode.world
        cubes = world.state_cubes(plan)                                                       # [T, n, 3]
        self.first_cubes = cubes[0]                           # where the plan starts each cube (`aim`)
        step = np.linalg.norm(np.diff(cubes, axis=0), axis=-1)
        self.carried = np.concatenate([step, np.zeros((1, world.cubes))], axis=0) > CARRIED   # [T, n]
        # [T, n]: the plan leaves the cube where it is from this frame to its end
        self.settled = (np.linalg.norm(cubes - cubes[-1], axis=-1) <= CARRIED)[::-1].cumprod(axis=0)[::-1] > 0
        self.missing = np.zeros(world.cubes, dtype=int)
        self.misplaced = np.zeros(world.cubes, dtype=int)
        # a one-cube controller (the move planner's, cube-wise) sees the arm and the cube it works on; a
        # two-cube one also that cube's nearest neighbour
        self.cubewise = episode.controller.world.cubes < world.cubes
        self.active = world.active_cubes(plan) if self.cubewise else None
        self.on_stack = (stack_moves(cubes, self.active) if self.cubewise and episode.stack_controller is not None
                         else None)

    def action(self) -> np.ndarray:
        ep = self.episode
        ahead, togo = subgoal(self.frame, len(self.plan), SUBGOAL_STEPS)
        event = self.next_event()
        if event is not None and ahead > self.events[event]:
            ahead = int(self.events[event])
            togo = max(1, ahead - self.frame)
        ob, goal = ep.ob, self.plan[ahead].copy()
        goal[:3] = self.aim(ahead)
        controller = ep.controller
        if self.cubewise:
            frame = min(self.frame, len(self.plan) - 1)
            if self.on_stack is not None and self.on_stack[frame]:
                controller = ep.stack_controller
            ob, goal = ep.world.cube_view(ob, goal, int(self.active[frame]), controller.world.cubes)
        action = np.clip(controller.act(ob[None], goal[None], togo)[0], -1.0, 1.0)
        grip, wanted = ep.states[-1][STATE_GRIP], self.plan[ahead, STATE_GRIP]       # real and planned
        if ep.gripper_rules and wanted < grip - REOPEN:
            action[ACTION_GRIP] = min(action[ACTION_GRIP], wanted - grip)
        return action

    def next_event(self) -> int | None:
        """The index of the next gripper event within the subgoal's reach whose planned effector the real
        one has not reached (nor waited `WAIT` steps for), else None."""
        for k, e in enumerate(self.events):
            if e < self.frame:
                continue
            if e > self.frame + SUBGOAL_STEPS or self.waited[k] >= self.wait:
                return None
            far = np.linalg.norm(self.episode.states[-1][:3] - self.aim(e)) > ARRIVE    # states[-1]: the real one
            return k if far else None
        return None

    def aim(self, k: int) -> np.ndarray:
        """Where the effector should be at the plan's frame `k`: the planned effector, shifted while a cube
        is in the gripper both there (on its way: `CUBE_SIZE` or more from where the plan starts it) and in
        the real state by the planned grip's offset less the real one's, so that the carried cube, not the
        effector, goes where the plan has it (with the rules on)."""
        planned, state = self.plan[k], self.episode.states[-1]
        if not self.episode.gripper_rules or planned[STATE_GRIP] < GRIPPING or state[STATE_GRIP] < GRIPPING:
            return planned[:3]
        cubes, real = self.episode.world.state_cubes(np.stack([planned, state]))              # [n, 3] each
        held = ((np.linalg.norm(cubes - planned[:3], axis=-1) <= HELD)
                & (np.linalg.norm(cubes - self.first_cubes, axis=-1) >= CUBE_SIZE)
                & (np.linalg.norm(real - state[:3], axis=-1) <= HELD))
        if not held.any():
            return planned[:3]
        i = int(np.flatnonzero(held)[0])
        return planned[:3] + (cubes[i] - planned[:3]) - (real[i] - state[:3])

    def observe(self, ob: np.ndarray, terminated: bool) -> bool:
        ep = self.episode
        ep.ob = ob
        state = ep.world.plan_states(ob)
        ep.states.append(state)
        event = self.next_event()
        if event is not None and self.frame >= self.events[event]:
            self.waited[event] += 1
        else:
            self.frame += 1
        frame = min(self.frame, len(self.plan) - 1)
        carried = self.carried[frame]
        real, planned, before = ep.world.state_cubes([state, self.plan[frame], ep.states[-2]])      # [n, 3] each
        away = np.linalg.norm(real - state[:3], axis=-1) > HELD
        self.missing = np.where(carried & away, self.missing + 1, 0)
        off = (np.linalg.norm(real - planned, axis=-1) > MISPLACED) & (np.linalg.norm(real - before, axis=-1) <= CARRIED)
        self.misplaced = np.where(self.settled[frame] & off & ep.stop_misplaced, self.misplaced + 1, 0)
        lost = bool((self.missing >= LOST_STEPS).any() or (self.misplaced >= LOST_STEPS).any())
        if lost:
            ep.off_plan += 1
        return bool(terminated) or lost or self.frame >= len(self.plan) - 1 + SETTLE_STEPS
