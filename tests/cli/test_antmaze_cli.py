"""The ant mazes through the command line: `dataset`, `train-controller`, `eval` and `plan` with the
privileged planners on tiny files, and bad input as one line."""

import json

from cmctd.planning.dataset_file import save_dataset


def test_ant_dataset_command_makes_and_describes_stitch_data(tmp_path, capsys):
    from cmctd.cluster.cli import main

    out = tmp_path / "s.npz"
    assert main(["dataset", "--env", "antmaze-medium-stitch-v0", "--episodes", "2", "--val-episodes", "1",
                 "--workers", "1", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["dataset", "--env", "antmaze-medium-stitch-v0", "--out", str(out), "--stats"]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [r["episodes"] for r in rows] == [2, 1] and all(r["episode_length"] == 201 for r in rows)
    assert all(r["end_in_goal_cell_fraction"] == 1.0 for r in rows)


def test_ant_controller_trains_and_the_privileged_planners_run(ant, navigate, tmp_path, capsys):
    from cmctd.cluster.cli import main

    train, val = navigate
    path = tmp_path / "nav.npz"
    save_dataset(path, train, "antmaze-medium-navigate")
    save_dataset(tmp_path / "nav-val.npz", val, "antmaze-medium-navigate")
    from cmctd.antmaze.data import ant_episodes
    from cmctd.planning.goal_controller import load_controller

    stitch = tmp_path / "st.npz"
    for split, f in (("train", stitch), ("val", tmp_path / "st-val.npz")):
        save_dataset(f, ant_episodes(ant, "stitch", 0, split, 0, 2), "antmaze-medium-stitch")
    ckpt = tmp_path / "c.pt"
    assert main(["train-controller", "--env", "antmaze-medium", "--dataset", str(path), "--stitch-dataset",
                 str(stitch), "--steps", "20", "--batch", "64", "--threads", "1", "--eval-starts", "2",
                 "--eval-window", "10", "--out", str(ckpt)]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.startswith("{")]
    assert [r["policy"] for r in rows] == ["learned", "replay", "still"] and rows[1]["success_pct"] == 100.0
    info = load_controller(ckpt, ant).info
    assert info["data"] == ["navigate", "stitch"] and info["episodes"] == 2 * 5 + 2      # 200-step pieces
    only = tmp_path / "n.pt"
    assert main(["train-controller", "--env", "antmaze-medium", "--dataset", str(path), "--navigate-only",
                 "--steps", "2", "--batch", "8", "--threads", "1", "--eval-starts", "1", "--eval-window", "10",
                 "--out", str(only)]) == 0
    assert load_controller(only, ant).info["command"].endswith("--navigate-only")
    capsys.readouterr()
    runs = tmp_path / "ev"
    assert main(["eval", "--env", "antmaze-medium", "--planner", "oracle,expert", "--tasks", "3", "--seeds", "0",
                 "--max-steps", "300", "--ant-controller", str(ckpt), "--out", str(runs)]) == 0
    results = json.loads((runs / "results.json").read_text())
    by = {r["planner"]: r for r in results["runs"]}
    assert by["expert"]["success"] and by["expert"]["physical_min"] == by["expert"]["steps"]
    assert (runs / "antmaze-medium-expert-task3-s0.png").is_file() or any(runs.glob("*.png"))
    plan = tmp_path / "plan"
    assert main(["plan", "--env", "antmaze-medium", "--task", "3", "--composer", "expert", "--ant-controller",
                 str(ckpt), "--out", str(plan)]) == 0
    record = json.loads(next(plan.glob("*.json")).read_text())
    assert len(record["executed"]) == record["steps"] + 1 and record["flipped"] is False


def test_ant_diffusion_planners_run_from_the_command_line(tmp_path, capsys):
    """`eval` with the shipped medium planner, knowledge and controller: a short run per composer, its
    JSON naming the data knowledge and the planner's checkpoint."""
    from cmctd.cluster.cli import main

    out = tmp_path / "ev"
    assert main(["eval", "--env", "antmaze-medium-stitch-v0", "--planner", "online,preplan", "--tasks", "3",
                 "--seeds", "0", "--samples", "6", "--budget", "3", "--max-steps", "60", "--backend", "inprocess",
                 "--out", str(out)]) == 0
    runs = json.loads((out / "results.json").read_text())["runs"]
    assert [r["planner"] for r in runs] == ["online", "preplan"]
    assert all(r["knowledge"] == "data" and 0 < r["steps"] <= 60 for r in runs)
    assert len(list(out.glob("*.png"))) == 2


def test_ant_bad_input_is_one_line(tmp_path, capsys):
    from cmctd.cluster.cli import main

    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"junk")
    assert main(["eval", "--env", "antmaze-medium", "--ant-controller", str(bad)]) == 2
    assert main(["eval", "--env", "antmaze-medium", "--planner", "online", "--ant-controller", str(bad)]) == 2
    assert main(["train-controller", "--env", "antmaze-large", "--dataset", str(tmp_path / "none.npz")]) == 2
    assert main(["dataset", "--env", "antmaze-huge-stitch-v0"]) == 2
    assert main(["eval", "--env", "antmaze-medium", "--planner", "online", "--checkpoint", str(bad)]) == 2
    assert main(["train", "--env", "antmaze-medium", "--dataset", str(tmp_path / "none.npz")]) == 2
    assert main(["train", "--env", "antmaze-medium", "--horizon", "50"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 7 and all(line.startswith("error: ") for line in err)
    assert "antmaze-large-navigate" in err[2] and "unknown world" in err[3]
    assert "damaged" in err[4] and "none.npz" in err[5] and "100 steps" in err[6]
