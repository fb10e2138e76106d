"""The cube controller: trains on hindsight goals, round-trips its checkpoint, is judged in MuJoCo from
restored data states (the data's own actions reproduce the data: the judge is exact)."""

import numpy as np
import pytest

from cmctd.artifacts import val_path

from cmctd.pointmaze import dataset as ds
from cmctd.cube import data as play_data
from cmctd.cube.world import load_cube_world
from cmctd.cube.controller import (ControllerTraining, evaluate_controller, hindsight_examples, load_controller,
                                   save_controller, train_controller)
from cmctd.errors import UserError


@pytest.fixture(scope="module")
def single():
    world = load_cube_world("cube-single")
    data = play_data.play_episodes(world, seed=0, split="val", first=0, count=2)
    return world, data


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


def test_controller_command_bad_input_is_one_line(tmp_path, capsys):
    from cmctd.cluster.cli import main

    assert main(["train-controller", "--env", "cube-nine"]) == 2
    assert main(["train-controller", "--env", "cube-single", "--dataset", str(tmp_path / "none.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("error: unknown env 'cube-nine'")
    assert err[1].startswith("error: dataset file") and "cmctd-cluster dataset --env cube-single" in err[1]


def test_the_cube_planner_trains_from_the_command_line(single, tmp_path, capsys):
    """`train --env`: the diffusion planner over planned cube states (effector, gripper, cubes)."""
    from cmctd.cluster.cli import main
    from cmctd.diffusion.model import load_checkpoint

    world, data = single
    path = tmp_path / f"{world.dataset_name}.npz"
    ds.save_dataset(path, data, world.name)
    ds.save_dataset(val_path(path), data, world.name)
    out = tmp_path / "planner.pt"
    assert main(["train", "--env", world.name, "--dataset", str(path), "--steps", "2", "--val-every", "2",
                 "--batch", "8", "--layers", "1", "--d-model", "32", "--threads", "1", "--out", str(out)]) == 0
    model = load_checkpoint(out, world.name)
    assert model.config.state_dim == world.state_dim == 7 and model.horizon == 200
    assert model.info["command"].startswith("cmctd-cluster train --env cube-single --horizon 200")
    assert "--first-frames 0.2" in model.info["command"]           # windows from resets, by default
    assert main(["train", "--env", world.name, "--dataset", str(path), "--first-frames", "2"]) == 2
    assert "--first-frames" in capsys.readouterr().err
    assert main(["train", "--maze", "medium", "--no-offsets"]) == 2
    assert "for cube envs" in capsys.readouterr().err
    assert main(["train", "--env", world.name, "--dataset", str(path), "--horizon", "15"]) == 2
    assert "multiple of 10" in capsys.readouterr().err
    # longer training in several runs: --init goes on from a checkpoint's weights
    more = tmp_path / "more.pt"
    tiny = ["--val-every", "2", "--batch", "8", "--layers", "1", "--d-model", "32", "--threads", "1"]
    assert main(["train", "--env", world.name, "--dataset", str(path), "--steps", "2", *tiny, "--init", str(out),
                 "--out", str(more)]) == 0
    again = load_checkpoint(more, world.name)
    assert again.info["init"]["checkpoint"] == model.content_hash and again.info["command"].endswith(f"--init {out}")
    assert not all(np.array_equal(a, b) for a, b in zip(again.net.state_dict().values(), model.net.state_dict().values()))
    assert model.config.offsets == world.offset_pairs              # effector-cube offsets by default
    # a checkpoint without offset features (the ablation) is extended with them by --init
    plain, grown = tmp_path / "plain.pt", tmp_path / "grown.pt"
    assert main(["train", "--env", world.name, "--dataset", str(path), "--steps", "2", *tiny, "--no-offsets",
                 "--out", str(plain)]) == 0
    assert load_checkpoint(plain, world.name).config.offsets == ()
    assert main(["train", "--env", world.name, "--dataset", str(path), "--steps", "2", *tiny, "--init", str(plain),
                 "--out", str(grown)]) == 0
    assert load_checkpoint(grown, world.name).config.offsets == world.offset_pairs
    capsys.readouterr()
    assert main(["train", "--env", world.name, "--dataset", str(path), "--steps", "2", "--layers", "2",
                 "--init", str(out)]) == 2
    assert capsys.readouterr().err.strip().startswith("error: checkpoint")


def test_a_cube_search_tree_runs_object_wise(single, tmp_path):
    """The PointMaze search tree over a cube world's objective: every candidate row guides one unsolved
    cube (mask on its position only); real data moving the cube to a goal is a valid arriving plan."""
    from cmctd.cube.knowledge import CUBE_GUIDANCE, CubeKnowledge, data_speed
    from cmctd.diffusion.model_server import ModelServer
    from cmctd.diffusion.network import NetConfig
    from cmctd.diffusion.training import TrainConfig, train
    from cmctd.search.tree import SearchSpec, SearchTree

    world, data = single
    states = world.plan_states(_episodes(data, "observations"))
    model = train(states[:1], states[1:], world.name,
                  net_config=NetConfig(state_dim=world.state_dim, grid_dim=0, fourier_period=1.0, plan_tokens=5,
                                       layers=1, d_model=32, ffn=64),
                  train_config=TrainConfig(steps=2, batch=8, val_every=2, val_batch=16, threads=1))
    model.info["speed"] = data_speed(states, world)
    assert 0.01 < model.info["speed"] < 0.05                      # the arm moves 1-3 cm per env step
    knowledge = CubeKnowledge.from_model(world, model)
    # a real stretch of the data in which the cube travels: its end is the goal
    cube = states[0][:, world.cube_dims(0)]
    t0 = int(np.argmax(np.linalg.norm(cube[50:] - cube[:-50], axis=-1) > 0.1))
    real = states[0][t0: t0 + 51]
    goal = tuple(real[-1, world.cube_dims(0)])
    spec = SearchSpec(target=goal, guidance=CUBE_GUIDANCE, tolerance=0.04, budget=3, samples=6, sim_samples=3,
                      max_concat=3, full_horizon=150)
    tree = SearchTree(knowledge, real[0], spec)
    request = tree.objective.request(real[:1], 6)
    assert request.mask[:, world.cube_dims(0)].all() and not request.mask[:, :4].any()
    assert request.hold == knowledge.hold_rule is not None          # sampled under the hold rule
    assert np.allclose(request.targets[:, world.cube_dims(0)], goal)
    scores = tree.objective.score(real[None], request)
    assert scores.valid[0] and scores.arrival[0] > 0 and scores.reward[0] > 0
    teleport = real.copy()
    teleport[25:, world.cube_dims(0)] += 0.2                        # a jump no arm makes
    assert not tree.objective.score(teleport[None], request).valid[0]
    tree.grow(ModelServer(model), np.random.default_rng(0))
    assert tree.expansions == 3 and all(seg.shape[1] == world.state_dim for seg in tree.plans())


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


def test_online_composer_and_replan_run_a_cube_task_end_to_end(single):
    """One planning call end to end on a tiny cube model: the Online Composer's tree and the Replan
    baseline over the object-wise objective, executed by the controller in MuJoCo."""
    from cmctd.cube.knowledge import CUBE_GUIDANCE, CubeKnowledge, data_speed
    from cmctd.planning.evaluation import run_cube_task
    from cmctd.diffusion.model_server import ModelServer
    from cmctd.diffusion.network import NetConfig
    from cmctd.planning.online import OnlineComposer
    from cmctd.planning.replan import ReplanPlanner
    from cmctd.diffusion.training import TrainConfig, train
    from cmctd.search.tree import SearchSpec

    world, data = single
    eps, acts = _episodes(data, "observations"), _episodes(data, "actions")
    states = world.plan_states(eps)
    model = train(states[:1], states[1:], world.name,
                  net_config=NetConfig(state_dim=world.state_dim, grid_dim=0, fourier_period=1.0, plan_tokens=5,
                                       layers=1, d_model=32, ffn=64),
                  train_config=TrainConfig(steps=2, batch=8, val_every=2, val_batch=16, threads=1))
    model.info["speed"] = data_speed(states, world)
    knowledge = CubeKnowledge.from_model(world, model)
    controller = train_controller(world, eps[:1], acts[:1], eps[1:], acts[1:],
                                  training=ControllerTraining(steps=5, batch=32, threads=1))
    spec = SearchSpec(target=(0.0, 0.0, 0.0), guidance=CUBE_GUIDANCE, tolerance=0.04, budget=2, samples=6,
                      sim_samples=3, max_concat=2, full_horizon=100)
    online = OnlineComposer(ModelServer(model), spec, knowledge)
    run = run_cube_task(world, 2, online, controller, seed=0, max_steps=60)
    assert run.result.planner == "online" and run.result.stats["expansions"] == 2
    assert 0 < run.result.steps <= 60 and run.result.physical_min == 0
    replan = ReplanPlanner(model, knowledge, samples=3, scales=CUBE_GUIDANCE, tolerance=0.04, execute=20)
    run = run_cube_task(world, 2, replan, controller, seed=0, max_steps=40)
    assert run.result.steps == 40 and run.result.stats["rounds"] == 2


def test_cube_eval_and_plan_commands_run_end_to_end(single, tmp_path, capsys):
    """`eval --env` and `plan --env` on tiny trained files: the table, results.json's schema, a PNG per
    run, and bad input as one line."""
    import json

    from cmctd.cluster.cli import main
    from cmctd.diffusion.model import load_checkpoint

    world, data = single
    path = tmp_path / f"{world.dataset_name}.npz"
    ds.save_dataset(path, data, world.name)
    ds.save_dataset(val_path(path), data, world.name)
    planner, controller = tmp_path / "planner.pt", tmp_path / "controller.pt"
    assert main(["train", "--env", world.name, "--dataset", str(path), "--steps", "2", "--val-every", "2",
                 "--batch", "8", "--layers", "1", "--d-model", "32", "--threads", "1", "--out", str(planner)]) == 0
    assert main(["train-controller", "--env", world.name, "--dataset", str(path), "--steps", "5", "--batch", "32",
                 "--threads", "1", "--eval-starts", "2", "--out", str(controller)]) == 0
    files = ["--checkpoint", str(planner), "--controller", str(controller)]
    out = tmp_path / "eval"
    assert main(["eval", "--env", world.name, "--planner", "online,replan,df", "--tasks", "2", "--seeds", "0",
                 "--budget", "2", "--samples", "6", "--max-steps", "30", "--out", str(out), *files]) == 0
    text = capsys.readouterr().out
    assert "cube-single" in text and "online" in text and "df" in text
    results = json.loads((out / "results.json").read_text())
    assert [s["planner"] for s in results["summaries"]] == ["online", "replan", "df"]
    assert all(0 <= s["success_pct"] <= 100 for s in results["summaries"])
    assert [r["query"] for r in results["runs"]] == ["task2"] * 3
    assert all(0 < r["steps"] <= 30 and isinstance(r["success"], bool) for r in results["runs"])
    assert "cache_hits" in results["runs"][0]["stats"]
    assert results["command"].startswith("cmctd-cluster eval --env cube-single") and results["knowledge_detail"]["hold"]
    assert results["planner_checkpoint"] == load_checkpoint(planner).content_hash
    assert sorted(p.name for p in out.glob("*.png")) == [f"cube-single-{n}-task2-s0.png" for n in ("df", "online", "replan")]
    plan_out = tmp_path / "plan"
    assert main(["plan", "--env", world.name, "--task", "2", "--composer", "df", "--out", str(plan_out), *files]) in (0, 1)
    record = json.loads((plan_out / "cube-single-df-task2-s0.json").read_text())
    assert len(record["executed"]) == record["steps"] + 1 and (plan_out / "cube-single-df-task2-s0.png").is_file()
    assert main(["plan", "--env", world.name, "--task", "2", "--composer", "df", "--no-hold", "--out", str(plan_out),
                 *files]) in (0, 1)
    assert json.loads((plan_out / "cube-single-df-task2-s0.json").read_text())["knowledge_detail"]["hold"] is False
    capsys.readouterr()
    assert main(["eval", "--env", world.name, "--tasks", "7", *files]) == 2
    assert main(["eval", "--env", world.name, "--planner", "distributed", *files]) == 2
    assert main(["eval", "--env", world.name, "--controller", str(planner), "--checkpoint", str(planner)]) == 2
    assert main(["plan", "--env", "cube-nine"]) == 2
    assert main(["eval", "--maze", "medium", "--env", world.name]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 5 and all(line.startswith("error: ") for line in err)
    assert "1-5" in err[0] and "distributed" in err[1] and "not a cube controller" in err[2]
