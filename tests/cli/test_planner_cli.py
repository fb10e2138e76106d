"""The PointMaze diffusion planner through the command line: `train`, `eval` and `plan` with a checkpoint
(a tiny model), and a bad checkpoint as one error line."""

import pytest

from cmctd.cluster.cli import main
from cmctd.diffusion.model import load_checkpoint, save_checkpoint


def test_cli_checkpoint_errors(tmp_path, capsys, tiny_model):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    code = main(["eval", "--maze", "medium", "--planner", "replan", "--checkpoint", str(bad),
                 "--tasks", "1", "--seeds", "0", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: cannot read checkpoint") and len(err.strip().splitlines()) == 1
    good = tmp_path / "m.pt"
    save_checkpoint(tiny_model, good)
    code = main(["eval", "--maze", "large", "--planner", "replan", "--checkpoint", str(good),
                 "--tasks", "1", "--seeds", "0", "--out", str(tmp_path / "o")])
    assert code == 2 and "trained on maze 'medium'" in capsys.readouterr().err


def test_train_cli_tiny(tmp_path, capsys):
    data = tmp_path / "d.npz"
    assert main(["dataset", "--maze", "medium", "--out", str(data), "--episodes", "6", "--val-episodes", "2"]) == 0
    out = tmp_path / "c.pt"
    assert main(["train", "--maze", "medium", "--dataset", str(data), "--steps", "3", "--batch", "8",
                 "--d-model", "32", "--layers", "1", "--threads", "1", "--out", str(out)]) == 0
    model = load_checkpoint(out, "medium")
    assert model.info["train_steps"] == 3 and "cmctd-cluster train --env pointmaze-medium" in model.info["command"]
    assert main(["train", "--maze", "medium", "--dataset", str(tmp_path / "missing.npz"), "--steps", "3",
                 "--out", str(out)]) == 2


def test_train_cli_snapshot_writes_the_weights_a_stopped_run_saved(tmp_path, capsys, monkeypatch):
    from cmctd.diffusion import training

    data = tmp_path / "d.npz"
    assert main(["dataset", "--maze", "medium", "--out", str(data), "--episodes", "6", "--val-episodes", "2"]) == 0
    out, half = tmp_path / "c.pt", tmp_path / "half.pt"
    command = ["train", "--maze", "medium", "--dataset", str(data), "--steps", "6", "--batch", "8",
               "--d-model", "32", "--layers", "1", "--threads", "1", "--out", str(out)]
    assert main(command + ["--snapshot", str(half)]) == 2 and "no saved state" in capsys.readouterr().err
    monkeypatch.setattr(training, "SAVE_EVERY", 2)
    step = training.Trainer.step

    def stop_at_4(self):
        if self.steps_done == 4:
            raise KeyboardInterrupt
        return step(self)

    monkeypatch.setattr(training.Trainer, "step", stop_at_4)
    assert main(command) == 130 and not out.exists()
    monkeypatch.setattr(training.Trainer, "step", step)
    assert main(command + ["--snapshot", str(half), "--restart"]) == 2
    assert main(command + ["--snapshot", str(half)]) == 0
    model = load_checkpoint(half, "medium")
    assert model.info["train_steps"] == 4 and model.info["snapshot_of"] == 6
    assert "--steps 6" in model.info["command"] and not out.exists()
    assert main(command) == 0 and load_checkpoint(out, "medium").info["train_steps"] == 6


def test_replan_and_online_run_end_to_end_with_a_tiny_model(tiny_model, tmp_path, capsys):
    ck = tmp_path / "m.pt"
    save_checkpoint(tiny_model, ck)
    code = main(["eval", "--maze", "medium", "--planner", "replan,online", "--checkpoint", str(ck),
                 "--tasks", "3", "--seeds", "0", "--budget", "2", "--samples", "4", "--ddim-steps", "3",
                 "--max-steps", "120", "--out", str(tmp_path / "ev")])
    assert code == 0
    import json
    runs = json.loads((tmp_path / "ev" / "results.json").read_text())["runs"]
    assert [r["planner"] for r in runs] == ["replan", "online"]
    assert runs[0]["stats"]["rounds"] >= 1 and runs[0]["steps"] <= 120
    online = runs[1]["stats"]      # the budget bounds each search; a run that ends short searches again
    assert online["expansions"] == 2 * online["searches"] or online["search_success"]
    code = main(["plan", "--maze", "medium", "--composer", "online", "--checkpoint", str(ck), "--task", "3",
                 "--budget", "2", "--samples", "4", "--ddim-steps", "3", "--out", str(tmp_path / "pl")])
    out = capsys.readouterr().out
    assert code in (0, 1) and "pointmaze-medium task3 online" in out
    assert (tmp_path / "pl" / "pointmaze-medium-online-task3-s0.png").read_bytes()[:4] == b"\x89PNG"
    record = json.loads((tmp_path / "pl" / "pointmaze-medium-online-task3-s0.json").read_text())
    assert record["plan"] and record["executed"][0] == pytest.approx([8.0, 16.0])  # task 3 starts in cell (5, 3)


def test_progress_flag_names_the_search_rule():
    from cmctd.cluster.cli import build_parser
    from cmctd.cluster.commands.options import settings_from_args

    parse = lambda *flags: settings_from_args(build_parser().parse_args(
        ["eval", "--env", "pointmaze-medium", *flags])).progress
    assert (parse(), parse("--progress", "novelty"), parse("--straight-progress")) == (None, "novelty", "straight")
    with pytest.raises(SystemExit):
        parse("--progress", "sideways")


def test_lookahead_takes_zero_and_refuses_negatives():
    from cmctd.cluster.cli import build_parser
    from cmctd.cluster.commands.options import runtime_from_args

    parse = lambda *flags: runtime_from_args(build_parser().parse_args(
        ["eval", "--env", "pointmaze-medium", *flags])).lookahead
    assert (parse("--lookahead", "0"), parse("--lookahead", "8")) == (0, 8)
    for bad in ("-1", "x", "101"):
        with pytest.raises(SystemExit):
            parse("--lookahead", bad)


def test_a_progress_rule_the_family_does_not_take_is_an_error_not_ignored():
    from types import SimpleNamespace

    from cmctd.errors import UserError
    from cmctd.planning.registry import progress_rule
    from cmctd.planning.settings import PlannerSettings

    cube = SimpleNamespace(name="cube-single", defaults=SimpleNamespace(progress="straight"))
    maze = SimpleNamespace(name="pointmaze-medium", defaults=SimpleNamespace(progress=None))
    assert progress_rule(cube, PlannerSettings()) == progress_rule(cube, PlannerSettings(progress="straight")) == "straight"
    with pytest.raises(UserError, match="straight progress only"):
        progress_rule(cube, PlannerSettings(progress="novelty"))
    assert progress_rule(maze, PlannerSettings()) == "free"
    assert progress_rule(maze, PlannerSettings(progress="novelty")) == "novelty"


def test_no_final_push_flag_reaches_the_objectives_candidate_requests():
    from types import SimpleNamespace

    import numpy as np

    from cmctd.cluster.cli import build_parser
    from cmctd.cluster.commands.options import settings_from_args
    from cmctd.planning.registry import search_spec
    from cmctd.pointmaze.objective import TargetObjective

    setup = SimpleNamespace(defaults=SimpleNamespace(guidance=(0.0, 1.0), tolerance=1.0, horizon=1000, progress=None),
                            model=SimpleNamespace(config=SimpleNamespace(state_dim=2)))
    knowledge = SimpleNamespace(step_limit=0.2)

    def request(*flags):
        settings = settings_from_args(build_parser().parse_args(["eval", "--env", "pointmaze-medium", *flags]))
        spec = search_spec(setup, settings)
        return TargetObjective(knowledge, spec, distance=lambda p: p[..., 0]).request(np.zeros((1, 2)), 4)

    assert request().final_push is None                      # default: every row pushed on every level
    assert request("--no-final-push").final_push.tolist() == [False] * 4
