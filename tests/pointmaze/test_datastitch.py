"""DataStitch: the stitch episodes joined by plausible planned bridges into trajectories five times as
long, their actions from a fitted inverse dynamics, a planner of a 500-step horizon trained on them and
run by the baselines; bad input as one line."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from cmctd.cluster.cli import main
from cmctd.diffusion.model import load_checkpoint, load_model
from cmctd.planning.dataset_file import load_dataset
from cmctd.pointmaze import dataset as ds
from cmctd.pointmaze.datastitch import FACTOR, InverseDynamics, bridge_ends, lengthen
from cmctd.pointmaze.family import guidance_set
from cmctd.pointmaze.knowledge_file import load_knowledge


def test_a_bridge_ends_at_its_first_arrival_and_only_if_nothing_before_it_is_implausible():
    plans = np.array([[[0.0, 0], [1, 0], [2, 0], [3, 0], [3, 0]]] * 3)
    targets = np.array([[3.0, 0], [2.0, 0], [9.0, 9]])
    def knowing(bad_step):
        return SimpleNamespace(warp=np.inf, blocked=bad_step)
    never = knowing(lambda a, b: np.zeros(a.shape[:-1], bool))
    assert bridge_ends(plans, targets, 0.1, never).tolist() == [3, 2, -1]
    second_step_bad = knowing(lambda a, b: np.broadcast_to(np.arange(a.shape[1]) == 1, a.shape[:-1]))
    assert bridge_ends(plans, targets, 0.1, second_step_bad).tolist() == [-1, -1, -1]
    last_step_bad = knowing(lambda a, b: np.broadcast_to(np.arange(a.shape[1]) == 3, a.shape[:-1]))
    assert bridge_ends(plans, targets, 0.1, last_step_bad).tolist() == [3, 2, -1]


def test_inverse_dynamics_fitted_on_the_data_gives_back_its_actions(medium):
    data = ds.generate_stitch(medium, 12, seed=3)
    episodes = ds.episodes_of(data)
    actions, velocities = data["actions"].reshape(episodes.shape), data["qvel"].reshape(episodes.shape)
    dynamics = InverseDynamics.fit(episodes[:10], actions[:10], velocities[:10])
    a, v = dynamics(episodes[11])
    assert np.abs(a[1:-1] - actions[11, 1:-1]).mean() < 0.01 * np.abs(actions).mean()
    assert np.abs(v[1:-1] - velocities[11, 1:-1]).mean() < 0.01          # the point's recorded velocity is ~0


def test_lengthened_trajectories_are_the_data_joined_by_plausible_bridges(medium):
    episodes = ds.episodes_of(ds.generate_stitch(medium, 100, seed=0))
    knowledge = load_knowledge(medium, "data")
    paths, source = lengthen(load_model("medium"), knowledge, episodes, guidance_set("medium"), seed=0, count=3)
    assert paths.shape == (3, FACTOR * 201, 2) and source.shape == (3, FACTOR * 201)
    real = source >= 0
    assert np.array_equal(paths[real], episodes.reshape(-1, 2)[source[real]])
    assert 0 < (~real).mean() < 0.5
    first = source[:, 0] // 201
    assert len(set(first.tolist())) == 3                        # each begins with its own episode
    steps = np.abs(np.diff(paths, axis=1)).max(axis=-1)
    assert steps.max() <= knowledge.warp + 1e-6
    bridges = ~real[:, 1:] | ~real[:, :-1]                     # the steps into, along and out of a bridge
    assert not knowledge.blocked(paths[:, :-1][bridges], paths[:, 1:][bridges]).any()
    again, _ = lengthen(load_model("medium"), knowledge, episodes, guidance_set("medium"), seed=0, count=3)
    assert np.array_equal(paths, again)


def test_datastitch_dataset_trains_a_500_step_planner_the_baselines_run(tmp_path, capsys):
    data = tmp_path / "d.npz"
    assert main(["dataset", "--env", "pointmaze-medium", "--out", str(data), "--episodes", "60",
                 "--val-episodes", "30"]) == 0
    long = tmp_path / "long.npz"
    assert main(["datastitch", "--env", "pointmaze-medium", "--dataset", str(data), "--out", str(long),
                 "--trajectories", "2"]) == 0
    assert "2 trajectories of 1005 steps" in capsys.readouterr().out
    made = load_dataset(long, "medium", extra=("cmctd_bridge",))
    assert len(made["observations"]) == 2 * 1005 and made["cmctd_bridge"].any() and made["terminals"].sum() == 2
    assert np.abs(made["actions"]).max() <= 1.0
    assert main(["train", "--env", "pointmaze-medium", "--dataset", str(data), "--horizon", "500",
                 "--steps", "2", "--out", str(tmp_path / "x.pt")]) == 2
    assert "too short for plans of 500" in capsys.readouterr().err
    assert main(["train", "--env", "pointmaze-medium", "--dataset", str(long), "--horizon", "55", "--steps", "2",
                 "--out", str(tmp_path / "x.pt")]) == 2
    out = tmp_path / "h500.pt"
    assert main(["train", "--env", "pointmaze-medium", "--dataset", str(long), "--horizon", "500", "--steps", "2",
                 "--batch", "4", "--d-model", "32", "--layers", "1", "--threads", "1", "--out", str(out)]) == 0
    model = load_checkpoint(out, "medium")
    assert model.horizon == 500 and model.config.plan_tokens == 10 and model.info["dataset"] == "long.npz"
    assert "--horizon 500" in model.info["command"]
    code = main(["eval", "--env", "pointmaze-medium", "--planner", "df", "--checkpoint", str(out), "--tasks", "1",
                 "--seeds", "0", "--ddim-steps", "2", "--max-steps", "60", "--no-png", "--out", str(tmp_path / "ev")])
    assert code == 0
    run, = json.loads((tmp_path / "ev" / "results.json").read_text())["runs"]
    assert run["planner"] == "df" and 0 < run["steps"] <= 60


def test_datastitch_is_for_mazes_and_needs_its_stitch_data(tmp_path, capsys):
    assert main(["datastitch", "--env", "cube-single"]) == 2
    assert main(["datastitch", "--env", "pointmaze-medium", "--dataset", str(tmp_path / "none.npz"),
                 "--out", str(tmp_path / "o.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == "error: cube-single is a cube world; this command is for pointmaze worlds"
    assert err[1].startswith("error: dataset file") and "does not exist" in err[1]
