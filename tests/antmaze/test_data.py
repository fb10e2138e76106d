"""Ant datasets: OGBench's layout (its own loader reads them), the protocol, determinism, bad files."""

import numpy as np
import pytest

from cmctd.antmaze import data as ant_data
from cmctd.errors import UserError


def test_stitch_episodes_follow_the_protocol(ant):
    d = ant_data.ant_episodes(ant, "stitch", 0, "train", 0, 3)
    assert d["observations"].shape == (3 * 201, 29) and d["actions"].shape == (603, 8)
    assert d["qpos"].shape == (603, 15) and d["qvel"].shape == (603, 14)
    assert np.flatnonzero(d["terminals"]).tolist() == [200, 401, 602]
    g = ant.world.geometry
    starts = g.xy_to_ij(d["observations"][::201, :2])
    assert all(g.bfs(tuple(s))[tuple(goal)] == 4 for s, goal in zip(starts, d["cmctd_goal_ij"]))
    stats = ant_data.ant_stats(ant, "stitch", d)
    assert stats["end_in_goal_cell_fraction"] == 1.0 and stats["flipped_fraction"] == 0.0
    assert np.abs(d["actions"]).max() <= 1.0
    again = ant_data.ant_episodes(ant, "stitch", 0, "train", 1, 1)          # an episode is its seed's alone
    assert np.array_equal(again["observations"], d["observations"][201:402])


def test_navigate_files_load_with_ogbench(ant, navigate, tmp_path):
    import ogbench

    train, val = navigate
    path = tmp_path / "antmaze-medium-navigate-v0.npz"
    from cmctd.planning.dataset_file import save_dataset

    save_dataset(path, train, "antmaze-medium-navigate")
    save_dataset(tmp_path / "antmaze-medium-navigate-v0-val.npz", val, "antmaze-medium-navigate")
    env, tr, va = ogbench.make_env_and_datasets("antmaze-medium-navigate-v0", dataset_path=str(path))
    assert tr["observations"].shape[1] == 29 and len(va["observations"]) > 0
    env.close()
    loaded = ant_data.load_ant(path, ant, "navigate")
    assert np.array_equal(loaded["observations"], train["observations"])
    with pytest.raises(UserError, match="not 'antmaze-medium-stitch'"):
        ant_data.load_ant(path, ant, "stitch")
    path.write_bytes(b"not a zip")
    with pytest.raises(UserError, match="cannot read dataset"):
        ant_data.load_ant(path, ant, "navigate")


def test_vertex_cells_leave_out_straight_hallways(ant):
    cells = {tuple(c) for c in ant_data.vertex_cells(ant)}
    grid = ant.world.geometry.grid
    for i, j in cells:
        assert not (grid[i - 1, j] == 0 and grid[i + 1, j] == 0 and grid[i, j - 1] == 1 and grid[i, j + 1] == 1)
    assert 0 < len(cells) < len(ant.world.geometry.free_cells)
