"""The cube controller: trains on hindsight goals, round-trips its checkpoint, is judged in MuJoCo from
restored data states (the data's own actions reproduce the data: the judge is exact)."""

import numpy as np
import pytest

from cmctd.cube import data as play_data
from cmctd.cube.world import load_cube_world
from cmctd.cube.controller import evaluate_controller
from cmctd.planning.goal_controller import (ControllerTraining, hindsight_examples, load_controller, save_controller,
                                           train_controller)
from cmctd.errors import UserError


def _episodes(data, key):
    return data[key].reshape(-1, play_data.EPISODE_STEPS, data[key].shape[-1])


def test_hindsight_goals_are_the_states_reached_later(single):
    world, data = single
    obs, goals, acts, steps = hindsight_examples(world, _episodes(data, "observations"), _episodes(data, "actions"),
                                                 10, np.random.default_rng(0))
    assert len(obs) == len(goals) == len(acts) == len(steps) == 2 * (play_data.EPISODE_STEPS - 10)
    assert steps.min() == 1 and steps.max() == 10
    for i in (0, 1, 500, len(obs) - 1):
        e, t = divmod(i, play_data.EPISODE_STEPS - 10)
        reached = data["observations"][e * play_data.EPISODE_STEPS + t + steps[i]]
        assert np.allclose(goals[i], world.plan_states(reached))
        assert np.array_equal(obs[i], data["observations"][e * play_data.EPISODE_STEPS + t])
    assert np.array_equal(acts[0], data["actions"][0])


def test_controller_trains_round_trips_and_is_judged(single, tmp_path):
    world, data = single
    eps, acts = _episodes(data, "observations"), _episodes(data, "actions")
    c = train_controller(world, eps[:1], acts[:1], eps[1:], acts[1:],
                         training=ControllerTraining(steps=30, batch=64, threads=1))
    assert len(c.info["val_loss"]) == 10 and np.isfinite(c.info["final_val_loss"])
    a = c.act(data["observations"][:4], world.plan_states(data["observations"][10:14]))
    assert a.shape == (4, 5) and np.abs(a).max() <= 1.0
    # the steps to go are an input: the same subgoal in 1 step asks for another action than in 10
    assert not np.allclose(c.act(data["observations"][:4], world.plan_states(data["observations"][10:14]), 1), a)
    path = tmp_path / "c.pt"
    save_controller(c, path)
    back = load_controller(path, world)
    assert np.array_equal(back.act(data["observations"][:4], world.plan_states(data["observations"][10:14])), a)
    replay = evaluate_controller(c, data, starts=6, policy="replay")
    assert replay["success_pct"] == 100.0 and replay["effector_error_median_m"] < 1e-3
    still = evaluate_controller(c, data, starts=6, policy="still")
    assert still["effector_error_median_m"] > replay["effector_error_median_m"]
    # over a whole plan's window the judge still compares with where the data went: exact for a replay
    long = evaluate_controller(c, data, starts=3, policy="replay", window=60, tolerance=0.04)
    assert long["window"] == 60 and long["success_pct"] == 100.0
    with pytest.raises(UserError, match="longer than the held-out episodes"):
        evaluate_controller(c, data, starts=1, window=5000)
    with pytest.raises(UserError, match="not 'cube-double'"):
        load_controller(path, load_cube_world("cube-double"))
    (tmp_path / "bad.pt").write_bytes(path.read_bytes()[:200])
    with pytest.raises(UserError, match="damaged"):
        load_controller(tmp_path / "bad.pt", world)


def test_arm_frame_controller_sees_no_height_and_round_trips(single, tmp_path):
    world, data = single
    obs = data["observations"][:4].copy()
    raised = obs.copy()
    raised[:, 0:6] += 0.3                              # other joint angles
    raised[:, 14] += 0.8                               # effector 8 cm higher (scaled by 10) ...
    raised[:, 21] += 0.8                               # ... and the cube with it: a grasp from a stack
    assert np.allclose(world.arm_frame_obs(obs), world.arm_frame_obs(raised), atol=1e-12)
    assert world.arm_frame_obs(obs).shape == (4, world.arm_frame_dim)
    eps, acts = _episodes(data, "observations"), _episodes(data, "actions")
    c = train_controller(world, eps[:1], acts[:1], eps[1:], acts[1:], arm_frame=True,
                         training=ControllerTraining(steps=20, batch=64, threads=1))
    goals = world.plan_states(obs) + [0.0, 0.0, -0.02, 0.5, 0.0, 0.0, 0.0]
    up = world.plan_states(raised) + [0.0, 0.0, -0.02, 0.5, 0.0, 0.0, 0.0]
    assert np.allclose(c.act(obs, goals), c.act(raised, up), atol=1e-6)
    save_controller(c, tmp_path / "c.pt")
    back = load_controller(tmp_path / "c.pt", world)
    assert back.config.arm_frame and np.array_equal(back.act(obs, goals), c.act(obs, goals))
