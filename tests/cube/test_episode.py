"""One cube task in MuJoCo: its goal read from the goal observation, plans followed by the controller."""

import numpy as np
import pytest

from tests.cube.test_controller import _episodes

from cmctd.planning.goal_controller import ControllerTraining, train_controller
from cmctd.errors import UserError


def test_a_cube_episode_reads_its_goal_from_the_goal_observation_and_follows_plans(single):
    from cmctd.cube.episode import STEP_LIMITS, CubeEpisode

    world, data = single
    eps, acts = _episodes(data, "observations"), _episodes(data, "actions")
    c = train_controller(world, eps[:1], acts[:1], eps[1:], acts[1:],
                         training=ControllerTraining(steps=5, batch=32, threads=1))
    ep = CubeEpisode(world, 1, c, seed=0)
    try:
        task_goal = ep.env.unwrapped.task_infos[0]["goal_xyzs"]            # the evaluator's view
        assert np.allclose(ep.goal_cubes, task_goal, atol=0.02)
        assert ep.max_steps == STEP_LIMITS[1] and ep.start_state.shape == (world.state_dim,)
        plan = np.repeat(ep.start_state[None], 31, axis=0)
        result = ep.follow(plan)
        assert result.steps == 30 + 20 and ep.steps == 50 and len(ep.states) == 51
        assert not ep.success
    finally:
        ep.close()
    with pytest.raises(UserError, match="cube tasks are 1-5, got 6"):
        CubeEpisode(world, 6, c)


class _StillController:
    """Zero actions: the arm stays where the reset put it (a grasp that never happens)."""

    def __init__(self, world):
        self.world = world

    def act(self, obs, goal_states, steps=None):
        return np.zeros((len(obs), 5))


@pytest.mark.parametrize("cubes", ["cube-single", "cube-double"])
def test_a_plan_that_carries_a_cube_the_gripper_never_took_is_abandoned(cubes):
    """A plan lifting cube 0 while the real cube stays on the table, away from the gripper, is given up
    after `LOST_STEPS`, so that the planner plans again from the real state; a plan that carries nothing
    is followed to its end (a one-cube controller is applied cube-wise in the two-cube world)."""
    from cmctd.cube.episode import LOST_STEPS, SETTLE_STEPS, CubeEpisode
    from cmctd.cube.world import load_cube_world

    world = load_cube_world(cubes)
    ep = CubeEpisode(world, 1, _StillController(load_cube_world("cube-single")), seed=0)
    try:
        plan = np.repeat(ep.start_state[None], 61, axis=0)
        lifted = plan.copy()
        lifted[:, world.cube_dims(0)] += np.linspace(0, 1, 61)[:, None] * [0.0, 0.0, 0.3]
        assert ep.follow(lifted).steps == LOST_STEPS and ep.off_plan == 1
        assert ep.follow(plan).steps == 60 + SETTLE_STEPS and ep.off_plan == 1
    finally:
        ep.close()


def test_a_plan_that_puts_a_cube_where_the_real_one_is_not_is_abandoned():
    """A plan in which cube 0 stands 3 cm from where the real one rests, for the rest of the plan (a
    placement that landed off its spot), is given up after `LOST_STEPS`; with `stop_misplaced` off (the
    tracking benchmark) it is followed to its end."""
    from cmctd.cube.episode import LOST_STEPS, SETTLE_STEPS, CubeEpisode
    from cmctd.cube.world import load_cube_world

    world = load_cube_world("cube-double")
    ep = CubeEpisode(world, 1, _StillController(load_cube_world("cube-single")), seed=0)
    try:
        plan = np.repeat(ep.start_state[None], 61, axis=0)
        plan[:, world.cube_dims(0)] += [0.03, 0.0, 0.0]
        assert ep.follow(plan).steps == LOST_STEPS and ep.off_plan == 1
        ep.stop_misplaced = False
        assert ep.follow(plan).steps == 60 + SETTLE_STEPS and ep.off_plan == 1
    finally:
        ep.close()


def test_the_moves_from_or_onto_a_stack_are_the_ones_marked_for_the_stack_controller():
    """`stack_moves`: a run of frames on one cube is a stack move when the cube rests above the table
    where the run begins (taken off a stack) or where it comes to rest after it (put on one), also when
    the run ends before the cube is let go."""
    from cmctd.cube.episode import stack_moves

    t = 30
    cubes = np.zeros((t, 2, 3))
    cubes[..., 2] = 0.02
    cubes[:5, 0, 2] = 0.06                           # cube 0 starts on cube 1 and is put on the table
    cubes[5:10, 0, 2] = np.linspace(0.08, 0.03, 5)
    active = np.r_[np.zeros(10, int), np.ones(10, int), np.zeros(10, int)]
    on_stack = stack_moves(cubes, active)
    assert on_stack[:10].all() and not on_stack[10:20].any() and not on_stack[20:].any()
    onto = cubes.copy()                              # cube 1 then goes onto cube 0; its run ends mid-descent
    onto[10:25, 1, 2] = np.linspace(0.03, 0.07, 15)
    onto[25:, 1, 2] = 0.06
    active = np.r_[np.zeros(10, int), np.ones(15, int), np.zeros(5, int)]
    assert stack_moves(onto, active)[10:25].all() and not stack_moves(onto, active)[25:].any()
    table = onto.copy()                              # the same, put down on the table: no stack move
    table[25:, 1, 2] = 0.02
    assert not stack_moves(table, active)[10:].any()


class _CountingController(_StillController):
    def __init__(self, world):
        super().__init__(world)
        self.calls = 0

    def act(self, obs, goal_states, steps=None):
        self.calls += 1
        return super().act(obs, goal_states, steps)


def test_a_stack_move_runs_on_the_stack_controller_and_a_table_move_on_the_table_one():
    from cmctd.cube.episode import CubeEpisode
    from cmctd.cube.world import load_cube_world

    one = load_cube_world("cube-single")
    world = load_cube_world("cube-double")
    table, stack = _CountingController(one), _CountingController(one)
    ep = CubeEpisode(world, 1, table, seed=0, stack_controller=stack)
    try:
        ep.stop_misplaced = False
        plan = np.repeat(ep.start_state[None], 21, axis=0)
        ep.follow(plan)                              # nothing leaves the table
        assert table.calls > 0 and stack.calls == 0
        up = plan.copy()                             # cube 0 planned onto cube 1
        onto = ep.start_state[world.cube_dims(1)] + [0.0, 0.0, 0.04]
        up[:, world.cube_dims(0)] += np.linspace(0, 1, 21)[:, None] * (onto - ep.start_state[world.cube_dims(0)])
        calls = table.calls
        ep.follow(up)
        assert stack.calls > 0 and table.calls == calls
    finally:
        ep.close()


class _SeeingController(_StillController):
    """Records what it is shown."""

    def __init__(self, world):
        super().__init__(world)
        self.seen = []

    def act(self, obs, goal_states, steps=None):
        self.seen.append((np.array(obs[0]), np.array(goal_states[0])))
        return super().act(obs, goal_states, steps)


def test_a_two_cube_stack_controller_sees_the_moved_cube_and_its_nearest_neighbour():
    """A cube-double controller run cube-wise in cube-triple (`CubeWorld.cube_view`) is shown the arm, the
    cube the plan moves and the cube nearest it, and is asked to hold that neighbour where the plan does."""
    from cmctd.cube.episode import CubeEpisode
    from cmctd.cube.world import load_cube_world

    world = load_cube_world("cube-triple")
    table, stack = _CountingController(load_cube_world("cube-single")), _SeeingController(load_cube_world("cube-double"))
    ep = CubeEpisode(world, 2, table, seed=0, stack_controller=stack)
    try:
        ep.stop_misplaced = False
        start = ep.start_state
        cubes = world.state_cubes(start)
        near = world.nearest_cube(ep.ob, 0)
        gaps = np.linalg.norm(cubes - cubes[0], axis=-1)
        assert near == int(np.argsort(gaps)[1])
        plan = np.repeat(start[None], 21, axis=0)    # cube 0 planned onto its nearest neighbour
        onto = cubes[near] + [0.0, 0.0, 0.04]
        plan[:, world.cube_dims(0)] += np.linspace(0, 1, 21)[:, None] * (onto - cubes[0])
        first = np.array(ep.ob)
        ep.follow(plan)
        obs, goal = stack.seen[0]
        assert obs.shape == (37,) and goal.shape == (10,)
        assert np.allclose(goal[4:7], plan[10, world.cube_dims(0)])     # the subgoal 10 frames ahead
        assert np.allclose(goal[7:10], cubes[near])                     # the neighbour held in place
        assert np.array_equal(obs[:19], first[:19]) and np.array_equal(obs[19:28], first[world.cube_obs(0)])
        assert np.array_equal(obs[28:], first[world.cube_obs(int(near))])
    finally:
        ep.close()


class _ReachingController(_SeeingController):
    """Moves the effector toward the goal's; the gripper: `grip` (0: left alone, 1: closing)."""

    def __init__(self, world, grip: float = 0.0):
        super().__init__(world)
        self.grip = grip

    def act(self, obs, goal_states, steps=None):
        super().act(obs, goal_states, steps)
        a = np.zeros((1, 5))
        a[0, :3] = np.clip(10 * (goal_states[0][:3] - self.world.plan_states(obs[0])[:3]), -1, 1)
        a[0, 4] = self.grip
        return a


def test_the_tracking_waits_for_the_effector_before_the_gripper_closes_or_opens(monkeypatch):
    """A plan whose gripper starts closing at frame 20 with its effector out of the arm's reach: the
    subgoal stops at frame 20's state (gripper still open) and the plan waits there `WAIT` steps before
    it goes on; with the planned effector where the arm can hold it, nothing waits. (This test's
    reaching controller sags 1.3 cm under its target, so it counts as arrived within 3 cm.)"""
    from cmctd.cube import episode
    from cmctd.cube.episode import SETTLE_STEPS, WAIT, CubeEpisode
    from cmctd.cube.world import load_cube_world

    monkeypatch.setattr(episode, "ARRIVE", 0.03)
    world = load_cube_world("cube-single")
    seeing = _ReachingController(world)
    ep = CubeEpisode(world, 1, seeing, seed=0)
    try:
        ep.stop_misplaced = False
        here = np.repeat(ep.start_state[None], 61, axis=0)
        here[20:, 3] = np.clip(here[20, 3] + np.linspace(0, 1, 41) * 10, 0, 1)
        assert ep.follow(here).steps == 60 + SETTLE_STEPS
        away = here.copy()
        away[:, 0] += 0.5
        seeing.seen.clear()
        assert ep.follow(away).steps == 60 + SETTLE_STEPS + WAIT
        goals = np.array([g for _, g in seeing.seen])
        assert np.allclose(goals[10: 20 + WAIT], away[20]) and goals[20 + WAIT + 1, 3] > away[20, 3]
    finally:
        ep.close()


@pytest.mark.parametrize("reopen", [True, False])
def test_a_gripper_the_controller_keeps_closed_opens_where_the_plan_has_it_open(reopen):
    """A controller that keeps closing the gripper, on a plan whose gripper stays open (a grasp closed on
    nothing, and the next move begins open): the gripper is commanded open to the plan's opening whenever
    it is `REOPEN` more closed; with the rule off it closes."""
    from cmctd.cube import episode
    from cmctd.cube.episode import REOPEN, CubeEpisode
    from cmctd.cube.world import load_cube_world

    world = load_cube_world("cube-single")
    ep = CubeEpisode(world, 1, _ReachingController(world, grip=1.0), seed=0, gripper_rules=reopen)
    try:
        ep.stop_misplaced = False
        plan = np.repeat(ep.start_state[None], 41, axis=0)
        plan[:, 3] = 0.0
        ep.follow(plan)
        last = np.array(ep.states)[-20:, 3]              # closed by up to 0.34 a step, opened again
        assert (last.mean() <= REOPEN + 0.15) if reopen else (last.min() > 0.6)
    finally:
        ep.close()


@pytest.mark.parametrize("rules", [True, False])
def test_a_carried_cube_is_aimed_where_the_plan_has_it_not_the_effector(rules):
    """A plan that carries the cube 10 cm with it centred in the gripper, and a real grip that holds the
    cube 2.5 cm off centre: mid-carry the effector's target is shifted by that offset, so that the cube
    lands on the planned spot. Not where the cube still stands at its start (the grasp), not where the
    real cube has left the gripper, not with the real gripper open, and not with the rules off."""
    from cmctd.cube.episode import CubeEpisode, SubgoalTracking
    from cmctd.cube.world import load_cube_world

    world = load_cube_world("cube-single")
    ep = CubeEpisode(world, 1, _ReachingController(world), seed=0, gripper_rules=rules)
    try:
        cube = world.cube_dims(0)
        plan = np.repeat(ep.start_state[None], 31, axis=0)
        plan[:, :3] = plan[:, cube] = plan[0, cube] + np.linspace(0, 1, 31)[:, None] * [0.1, 0.0, 0.0]
        plan[:, 3] = 0.6
        tracking = SubgoalTracking(ep, plan)
        grip = np.array([0.0, 0.025, 0.0])
        real = plan[20].copy()
        real[cube] = plan[20, :3] + grip
        ep.states.append(real)
        assert np.allclose(tracking.aim(20), plan[20, :3] - grip if rules else plan[20, :3])
        assert np.allclose(tracking.aim(0), plan[0, :3])                   # the cube at its start
        real[3] = 0.0
        assert np.allclose(tracking.aim(20), plan[20, :3])                # the real gripper open
        real[3], real[cube] = 0.6, plan[20, :3] + [0.0, 0.1, 0.0]
        assert np.allclose(tracking.aim(20), plan[20, :3])                # the cube out of the gripper
    finally:
        ep.close()


def test_the_same_seed_gives_the_same_goal_to_the_bit():
    """OGBench settles a task's goal scene with two steps of an unseeded random action, which moves the
    goal cubes by ~1e-17 m from reset to reset; the episode's goal does not move (else the same seed
    searches differently)."""
    from cmctd.cube.episode import CubeEpisode
    from cmctd.cube.world import load_cube_world

    world = load_cube_world("cube-quadruple")
    episodes = [CubeEpisode(world, 1, _StillController(load_cube_world("cube-single")), seed=0) for _ in range(3)]
    try:
        assert len({ep.target.tobytes() for ep in episodes}) == 1
        assert len({ep.start_state.tobytes() for ep in episodes}) == 1
    finally:
        for ep in episodes:
            ep.close()
