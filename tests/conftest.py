import os

import pytest

from cmctd.pointmaze.world import load_world


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path, monkeypatch):
    """Every test gets its own CMCTD_HOME, so no test reads or writes the user's cache."""
    monkeypatch.setenv("CMCTD_HOME", str(tmp_path / "cmctd-home"))


@pytest.fixture(scope="session")
def medium():
    return load_world("medium")


@pytest.fixture(scope="session")
def giant():
    return load_world("giant")


def pytest_configure(config):
    os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def tiny_model():
    """A 30-step model on 12 medium episodes: fixed weights for shape and plumbing tests."""
    import torch

    from cmctd.pointmaze import dataset as ds
    from cmctd.diffusion.network import NetConfig
    from cmctd.diffusion.training import TrainConfig, train

    torch.set_num_threads(1)
    w = load_world("medium")
    tr = ds.episodes_of(ds.generate_stitch(w, episodes=12, seed=0))
    va = ds.episodes_of(ds.generate_stitch(w, episodes=3, seed=1))
    lo, hi = w.geometry.bounds
    net = NetConfig(frame_stack=5, plan_tokens=4, d_model=32, layers=1, heads=2, ffn=64,
                    extent=(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])))
    return train(tr, va, "medium", net_config=net,
                 train_config=TrainConfig(steps=30, batch=32, warmup=5, val_every=15, val_batch=64, threads=1))


@pytest.fixture(scope="session")
def move():
    """A real stretch of cube-single play data in which the cube travels 10+ cm: (world, knowledge, states)."""
    import numpy as np

    from cmctd.cube import data as play_data
    from cmctd.cube.world import load_cube_world
    from cmctd.cube.knowledge import CubeKnowledge, data_speed

    world = load_cube_world("cube-single")
    data = play_data.play_episodes(world, seed=0, split="val", first=0, count=1)
    states = world.plan_states(data["observations"])
    cube = states[:, world.cube_dims(0)]
    t0 = int(np.argmax(np.linalg.norm(cube[50:] - cube[:-50], axis=-1) > 0.1))
    return world, CubeKnowledge(world, data_speed(states[None], world)), states[t0: t0 + 51]


@pytest.fixture(scope="session")
def single():
    """Two held-out cube-single play episodes: (world, data); the cube tests and the cube CLI tests read it."""
    from cmctd.cube import data as play_data
    from cmctd.cube.world import load_cube_world

    world = load_cube_world("cube-single")
    data = play_data.play_episodes(world, seed=0, split="val", first=0, count=2)
    return world, data


@pytest.fixture(scope="session")
def tiny_visual_files(tmp_path_factory):
    """The tiny Visual PointMaze files (`tests/tiny_visual.py`), built once a session: (world, files)."""
    from tests.tiny_visual import make_files, small_data

    mp = small_data()
    try:
        return make_files(tmp_path_factory.mktemp("visual"))
    finally:
        mp.undo()


@pytest.fixture(scope="module")
def tiny(tiny_visual_files):
    """The tiny Visual PointMaze files, with the small-data limits in force for the rest of the module."""
    from tests.tiny_visual import small_data

    mp = small_data()
    yield tiny_visual_files
    mp.undo()



@pytest.fixture(scope="session")
def ant():
    from cmctd.antmaze.world import load_ant_world

    return load_ant_world("antmaze-medium")


@pytest.fixture(scope="session")
def navigate(ant):
    """Three real navigate episodes (1001 steps) of the medium maze: (train split of 2, val split of 1)."""
    from cmctd.antmaze.data import ant_episodes

    return (ant_episodes(ant, "navigate", 0, "train", 0, 2), ant_episodes(ant, "navigate", 0, "val", 0, 1))


@pytest.fixture(scope="session")
def tiny_controller(ant, navigate):
    """A controller trained 300 steps on the fixture's episodes (plumbing, not quality)."""
    from cmctd.antmaze.data import episodes
    from cmctd.planning.goal_controller import ControllerTraining, train_controller

    train, val = navigate
    parts = [episodes(d, k, 1001) for d in (train, val) for k in ("observations", "actions")]
    return train_controller(ant, *parts, training=ControllerTraining(steps=300, batch=256, threads=1))
