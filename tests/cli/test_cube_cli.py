"""The cube worlds through the command line: `train --env`, `train-controller`, `eval --env` and
`plan --env` on tiny trained files, and bad input as one line."""

import numpy as np

from cmctd.artifacts import val_path

from cmctd.planning import dataset_file


def test_controller_command_bad_input_is_one_line(tmp_path, capsys):
    from cmctd.cluster.cli import main

    assert main(["train-controller", "--env", "cube-nine"]) == 2
    assert main(["train-controller", "--env", "cube-single", "--dataset", str(tmp_path / "none.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("error: unknown world 'cube-nine'")
    assert err[1].startswith("error: dataset file") and "cmctd-cluster dataset --env cube-single" in err[1]


def test_controller_command_refuses_worlds_without_a_controller_and_other_families_flags(capsys):
    from cmctd.cluster.cli import main

    assert main(["train-controller", "--env", "pointmaze-medium"]) == 2
    assert main(["train-controller", "--env", "antmaze-medium", "--arm-frame"]) == 2
    assert main(["train-controller", "--env", "cube-single", "--navigate-only"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: pointmaze-medium is a pointmaze world; this command is for cube, antmaze worlds",
                   "error: --arm-frame is for cube worlds (cube-single, cube-double, cube-triple, cube-quadruple)",
                   "error: --navigate-only is for antmaze worlds (antmaze-medium, antmaze-large, antmaze-giant)"]


def test_the_cube_planner_trains_from_the_command_line(single, tmp_path, capsys):
    """`train --env`: the diffusion planner over planned cube states (effector, gripper, cubes)."""
    from cmctd.cluster.cli import main
    from cmctd.diffusion.model import load_checkpoint

    world, data = single
    path = tmp_path / f"{world.dataset_name}.npz"
    dataset_file.save_dataset(path, data, world.name)
    dataset_file.save_dataset(val_path(path), data, world.name)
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
    assert "--no-offsets is for cube worlds" in capsys.readouterr().err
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


def test_cube_eval_and_plan_commands_run_end_to_end(single, tmp_path, capsys):
    """`eval --env` and `plan --env` on tiny trained files: the table, results.json's schema, a PNG per
    run, and bad input as one line."""
    import json

    from cmctd.cluster.cli import main
    from cmctd.diffusion.model import load_checkpoint

    world, data = single
    path = tmp_path / f"{world.dataset_name}.npz"
    dataset_file.save_dataset(path, data, world.name)
    dataset_file.save_dataset(val_path(path), data, world.name)
    planner, controller = tmp_path / "planner.pt", tmp_path / "controller.pt"
    assert main(["train", "--env", world.name, "--dataset", str(path), "--steps", "2", "--val-every", "2",
                 "--batch", "8", "--layers", "1", "--d-model", "32", "--threads", "1", "--out", str(planner)]) == 0
    assert main(["train-controller", "--env", world.name, "--dataset", str(path), "--steps", "5", "--batch", "32",
                 "--threads", "1", "--eval-starts", "2", "--out", str(controller)]) == 0
    files = ["--checkpoint", str(planner), "--controller", str(controller), "--whole-plans"]
    out = tmp_path / "eval"
    assert main(["eval", "--env", world.name, "--planner", "online,replan,df", "--tasks", "2", "--seeds", "0",
                 "--budget", "2", "--samples", "6", "--max-steps", "30", "--plan-cache", "--out", str(out), *files]) == 0
    text = capsys.readouterr().out
    assert "cube-single" in text and "online" in text and "df" in text
    results = json.loads((out / "results.json").read_text())
    assert [s["planner"] for s in results["summaries"]] == ["online", "replan", "df"]
    assert all(0 <= s["success_pct"] <= 100 for s in results["summaries"])
    assert [r["query"] for r in results["runs"]] == ["task2"] * 3
    assert all(0 < r["steps"] <= 30 and isinstance(r["success"], bool) for r in results["runs"])
    assert "cache_hits" in results["runs"][0]["stats"] and results["knowledge_detail"]["plan_cache"]
    assert results["command"].startswith("cmctd-cluster eval --env cube-single") and results["knowledge_detail"]["hold"]
    assert results["planner_checkpoint"] == load_checkpoint(planner).content_hash
    from importlib.metadata import version
    assert results["versions"]["mujoco"] == version("mujoco")      # the physics the figures came from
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
    assert main(["eval", "--env", world.name, "--controller", str(planner), "--checkpoint", str(planner),
                 "--whole-plans"]) == 2
    assert main(["plan", "--env", "cube-nine"]) == 2
    assert main(["eval", "--maze", "medium", "--env", world.name]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 5 and all(line.startswith("error: ") for line in err)
    assert "1-5" in err[0] and "distributed" in err[1] and "not a controller" in err[2]


def test_the_move_planner_and_controller_train_and_run_every_cube_world(single, tmp_path, capsys):
    """`train --moves` makes the one-cube move planner from a play dataset; `eval` runs it with a one-cube
    controller (here one in the arm's frame) in a two-cube world (the move search is the default); a
    world's own planner without
    --whole-plans is one line."""
    import json

    from cmctd.cluster.cli import main
    from cmctd.planning.goal_controller import load_controller
    from cmctd.diffusion.model import load_checkpoint

    world, data = single
    path = tmp_path / f"{world.dataset_name}.npz"
    dataset_file.save_dataset(path, data, world.name)
    dataset_file.save_dataset(val_path(path), data, world.name)
    tiny = ["--val-every", "2", "--batch", "8", "--layers", "1", "--d-model", "32", "--threads", "1"]
    moves, controller, whole = tmp_path / "moves.pt", tmp_path / "moves-controller.pt", tmp_path / "whole.pt"
    assert main(["train", "--env", world.name, "--moves", "--dataset", str(path), "--steps", "2", *tiny,
                 "--out", str(moves)]) == 0
    model = load_checkpoint(moves, "cube-moves")
    assert model.config.state_dim == 7 and model.info["moves_from"] == "cube-single"
    assert model.config.goal_dims == (4, 5, 6)                    # told where its cube is to go
    assert set(model.info["workspace"]) == {"low", "high", "table_z"} and model.info["speed"] > 0
    assert main(["train", "--env", world.name, "--moves", "--dataset", str(path), "--steps", "2", *tiny,
                 "--init", str(moves), "--out", str(tmp_path / "again.pt")]) == 0
    assert main(["train-controller", "--env", world.name, "--dataset", str(path), "--steps", "5", "--arm-frame",
                 "--batch", "32", "--threads", "1", "--eval-starts", "2", "--out", str(controller)]) == 0
    assert load_controller(controller, world).config.arm_frame      # executed cube-wise in the arm's frame below
    out = tmp_path / "eval"
    assert main(["eval", "--env", "cube-double", "--planner", "online,replan,df", "--tasks", "1", "--seeds", "0",
                 "--budget", "2", "--samples", "6", "--max-steps", "30", "--checkpoint", str(moves),
                 "--controller", str(controller), "--out", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["knowledge_detail"]["search"] == "moves"
    assert not results["knowledge_detail"]["plan_cache"]          # the cache is off unless --plan-cache
    assert [r["planner"] for r in results["runs"]] == ["online", "replan", "df"]
    assert all(r["world"] == "cube-double" and 0 < r["steps"] <= 30 for r in results["runs"])
    assert main(["train", "--env", world.name, "--dataset", str(path), "--steps", "2", *tiny, "--out", str(whole)]) == 0
    capsys.readouterr()
    assert main(["eval", "--env", "cube-double", "--tasks", "1", "--checkpoint", str(whole)]) == 2
    assert main(["train", "--env", world.name, "--moves", "--dataset", str(path), "--steps", "2", *tiny,
                 "--init", str(whole) + "x"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "not the move planner" in err[0] and "--whole-plans" in err[0]


def _one_episode_dataset(tmp_path, name: str):
    """A play dataset of one episode of cube world `name` (the same one as its validation split); its path."""
    from cmctd.cube import data as play_data
    from cmctd.cube.world import load_cube_world

    world = load_cube_world(name)
    data = play_data.play_episodes(world, seed=0, split="val", first=0, count=1)
    path = tmp_path / f"{world.dataset_name}.npz"
    dataset_file.save_dataset(path, data, world.name)
    dataset_file.save_dataset(val_path(path), data, world.name)
    return path


def test_a_two_cube_controller_trains_on_every_cube_with_its_nearest_neighbour(tmp_path):
    """`train-controller --env cube-double --shares-of cube-triple`: each cube of each episode, with the
    cube nearest it at each step, is one two-cube episode; the file is a cube-double controller that the
    move search loads as its stack controller."""
    from cmctd.cluster.cli import main
    from cmctd.cube.files import load_cube_setup

    path = _one_episode_dataset(tmp_path, "cube-triple")
    out = tmp_path / "pairs.pt"
    assert main(["train-controller", "--env", "cube-double", "--shares-of", "cube-triple", "--dataset", str(path),
                 "--steps", "3", "--batch", "16", "--threads", "1", "--arm-frame", "--out", str(out)]) == 0
    setup = load_cube_setup("cube-quadruple", stack_controller=out)
    assert setup.stack_controller.world.name == "cube-double" and setup.stack_controller.config.arm_frame
    assert setup.stack_controller.info["episodes"] == 3 and setup.controller.world.name == "cube-single"


def test_a_one_cube_controller_trains_on_every_cubes_share_of_a_multi_cube_world(tmp_path, capsys):
    """`train-controller --env cube-single --shares-of cube-double`: each cube of each episode is one
    one-cube episode (the arm and that cube), so the controller trains on twice the episodes; it is a
    cube-single controller the move search can run cube-wise. Anything but cube-single from a multi-cube
    world is one line."""
    from cmctd.cluster.cli import main
    from cmctd.cube.world import load_cube_world
    from cmctd.planning.goal_controller import load_controller

    path = _one_episode_dataset(tmp_path, "cube-double")
    out = tmp_path / "shares.pt"
    assert main(["train-controller", "--env", "cube-single", "--shares-of", "cube-double", "--dataset", str(path),
                 "--steps", "3", "--batch", "16", "--threads", "1", "--arm-frame", "--out", str(out)]) == 0
    controller = load_controller(out, load_cube_world("cube-single"))
    assert controller.config.arm_frame and controller.info["data"] == ["cube-double"]
    assert controller.info["episodes"] == 2 and controller.info["command"].endswith("--shares-of cube-double --arm-frame")
    capsys.readouterr()
    assert main(["train-controller", "--env", "cube-triple", "--shares-of", "cube-quadruple"]) == 2
    assert main(["train-controller", "--env", "cube-double", "--shares-of", "cube-double"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all("--shares-of" in line for line in err)
