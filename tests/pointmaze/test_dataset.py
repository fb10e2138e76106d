import numpy as np
import ogbench
import pytest

from cmctd.artifacts import val_path

from cmctd.planning import dataset_file
from cmctd.pointmaze import dataset as ds
from cmctd.pointmaze.world import MAZES, load_world


@pytest.fixture(scope="module")
def medium_data():
    return ds.generate_stitch(load_world("medium"), episodes=60, seed=7)


def test_generation_is_deterministic_per_seed():
    w = load_world("medium")
    a = ds.generate_stitch(w, episodes=3, seed=1)
    b = ds.generate_stitch(w, episodes=3, seed=1)
    c = ds.generate_stitch(w, episodes=3, seed=2)
    for k in a:
        assert np.array_equal(a[k], b[k])
    assert not np.array_equal(a["observations"], c["observations"])


def test_stitch_protocol_statistics(medium_data):
    stats = ds.dataset_stats(load_world("medium"), medium_data)
    assert stats["episodes"] == 60 and stats["episode_length"] == ds.EPISODE_STEPS
    assert stats["hop_4_fraction"] == 1.0                     # every goal exactly 4 BFS cells away
    assert stats["end_at_goal_fraction"] > 0.8                # the expert gets there within 200 steps
    assert 0.97 < stats["speed_limit_fraction"] <= 1.0        # a == (s' - s) / 0.2 except at walls
    assert 0.55 < stats["mean_abs_action"] < 0.7              # unit direction + N(0, 0.5^2), clipped
    assert 0.2 < stats["clipped_fraction"] < 0.35
    assert stats["positions_in_walls"] == 0.0
    assert 7.0 < stats["mean_displacement"] < 15.0


def test_action_noise_is_gaussian_half(medium_data):
    w = load_world("medium")
    obs, acts = medium_data["observations"], medium_data["actions"]
    inside = np.all(np.abs(acts) < 0.999, axis=-1)
    # where nothing was clipped, action - expert direction is the noise itself
    g = w.geometry
    goals = np.repeat(medium_data["cmctd_goal_ij"].astype(int), ds.EPISODE_STEPS, axis=0)
    cells = g.xy_to_ij(obs)
    sub = np.array([g.ij_to_xy(g.next_cell(c, gl)) for c, gl in zip(cells[inside], goals[inside])])
    d = sub - obs[inside]
    noise = acts[inside] - d / (np.linalg.norm(d, axis=-1, keepdims=True) + 1e-6)
    # the unclipped part of N(0, 0.25) around a value in [-1, 1] is narrower than 0.5: check the range
    assert 0.3 < noise.std() < 0.5
    assert abs(noise.mean()) < 0.05


@pytest.mark.parametrize("maze", MAZES)
def test_files_load_through_ogbench(maze, tmp_path):
    w = load_world(maze)
    path = tmp_path / f"{ds.dataset_name(maze)}.npz"
    dataset_file.save_dataset(path, ds.generate_stitch(w, episodes=4, seed=0), maze)
    dataset_file.save_dataset(val_path(path), ds.generate_stitch(w, episodes=2, seed=1), maze)
    env, train, val = ogbench.make_env_and_datasets(ds.dataset_name(maze), dataset_path=str(path))
    assert train["observations"].shape == (4 * (ds.EPISODE_STEPS - 1), 2)
    assert val["observations"].shape == (2 * (ds.EPISODE_STEPS - 1), 2)
    assert np.allclose(train["next_observations"][0], train["observations"][1])
    assert env.unwrapped._maze_type == maze
    loaded = dataset_file.load_dataset(path, maze)
    ds.check_positions(w, loaded, path)
