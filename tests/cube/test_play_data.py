"""Cube play data: OGBench's layout, deterministic whatever the processes, resumable from part files."""

import numpy as np
import ogbench
import pytest

from cmctd.planning import dataset_file
from cmctd.pointmaze import dataset as ds
from cmctd.cube import data as play_data
from cmctd.cube.world import load_cube_world


@pytest.fixture(scope="module")
def double_episode():
    return play_data.play_episodes(load_cube_world("cube-double"), seed=0, split="train", first=0, count=1)


def test_an_episode_follows_the_play_protocol(double_episode):
    world = load_cube_world("cube-double")
    d = double_episode
    assert d["observations"].shape == (play_data.EPISODE_STEPS, world.obs_dim)
    assert d["actions"].shape == (play_data.EPISODE_STEPS, 5) and np.abs(d["actions"]).max() <= 1.0
    assert d["terminals"].sum() == 1 and d["terminals"][-1]
    stats = play_data.play_stats(world, d)
    assert stats["cube_moving_fraction"] > 0.2             # the oracle picks and places all episode long
    assert stats["cube_lifted_fraction"] > 0.1
    # the observation's cube positions are the simulator's (qpos: arm joints, gripper, then cube joints)
    cube0 = world.cube_positions(d["observations"])[:, 0]
    assert np.abs(cube0 - d["qpos"][:, 14:17]).max() < 1e-5


def test_parallel_parts_make_the_same_episodes_and_load_through_ogbench(tmp_path, monkeypatch, double_episode):
    world = load_cube_world("cube-double")
    monkeypatch.setattr(play_data, "CHUNK", 1)               # three parts over two processes
    path = tmp_path / f"{world.dataset_name}.npz"
    seen = []
    play_data.generate_play(world, path, episodes=2, val_episodes=1, seed=0, workers=2, progress=seen.append)
    assert seen[-1] == 3
    train = dataset_file.load_dataset(path, world.name, extra=())
    assert np.array_equal(train["observations"][: play_data.EPISODE_STEPS], double_episode["observations"])
    second = play_data.play_episodes(world, 0, "train", 1, 1)
    assert np.array_equal(train["actions"][play_data.EPISODE_STEPS:], second["actions"])
    env, tr, va = ogbench.make_env_and_datasets(world.dataset_name, dataset_path=str(path), compact_dataset=True)
    assert tr["observations"].shape == (2 * play_data.EPISODE_STEPS, world.obs_dim)
    assert va["observations"].shape == (play_data.EPISODE_STEPS, world.obs_dim)
    assert not list(tmp_path.glob(".*-parts"))                      # the part files are cleaned up


def test_an_interrupted_generation_reuses_its_finished_parts(tmp_path, monkeypatch, double_episode):
    world = load_cube_world("cube-double")
    monkeypatch.setattr(play_data, "CHUNK", 1)
    path = tmp_path / f"{world.dataset_name}.npz"
    parts = path.with_name(f".{path.stem}-seed0-parts")
    parts.mkdir()
    # a finished part of the earlier run (here: marked, so its reuse shows in the output)
    marked = dict(double_episode, actions=np.full_like(double_episode["actions"], 0.5))
    dataset_file.save_dataset(parts / "train-0000000-1.npz", marked, world.name)
    seen = []
    play_data.generate_play(world, path, episodes=1, val_episodes=1, seed=0, workers=1, progress=seen.append)
    assert seen[0] == 1                                               # counted as done from the start
    assert (dataset_file.load_dataset(path, world.name, extra=())["actions"] == 0.5).all()


def test_an_interrupt_stops_the_generation_at_once_and_keeps_finished_parts(tmp_path, monkeypatch):
    """Ctrl-C (here: raised as the first chunk finishes) does not wait for the chunks still queued."""
    import time

    world = load_cube_world("cube-single")
    monkeypatch.setattr(play_data, "CHUNK", 1)
    path = tmp_path / f"{world.dataset_name}.npz"
    calls, stopped = [], []

    def progress(done):
        calls.append(done)
        if len(calls) == 2:                   # the first is the count before any work
            stopped.append(time.perf_counter())
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        play_data.generate_play(world, path, episodes=1, val_episodes=5, seed=0, workers=1, progress=progress)
    assert time.perf_counter() - stopped[0] < 2.0                    # one episode takes longer than this
    parts = sorted(p.name for p in path.with_name(f".{path.stem}-seed0-parts").iterdir())
    assert parts[0] == "train-0000000-1.npz" and len(parts) <= 2 and not path.exists()


def test_foreign_dataset_files_are_refused(tmp_path, double_episode):
    path = tmp_path / "d.npz"
    dataset_file.save_dataset(path, double_episode, "cube-double")
    with pytest.raises(ds.UserError, match="is for 'cube-double', not 'cube-triple'"):
        dataset_file.load_dataset(path, "cube-triple", extra=())
