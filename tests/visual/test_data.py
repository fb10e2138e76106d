"""The Visual PointMaze navigate dataset (tiny: 60-step episodes)."""

import numpy as np

from tests.tiny_visual import STEPS

from cmctd.artifacts import val_path

from cmctd.planning import dataset_file
from cmctd.visual import data as visual_data


def test_navigate_episodes_follow_the_layout_and_load_through_ogbench(tiny):
    import ogbench.utils

    world, files = tiny
    d = ogbench.utils.load_dataset(str(files["data"]), ob_dtype=np.uint8, compact_dataset=True, add_info=True)
    assert d["observations"].shape == (2 * STEPS, 64, 64, 3) and d["observations"].dtype == np.uint8
    assert d["actions"].shape == (2 * STEPS, 2) and np.abs(d["actions"]).max() <= 1.0
    ours = dataset_file.load_dataset(files["data"], world.name, extra=())
    assert np.flatnonzero(ours["terminals"]).tolist() == [STEPS - 1, 2 * STEPS - 1]
    xy = d["qpos"][:, :2]
    assert (world.world.geometry.wall_clearance(xy) > 0).all()
    assert np.linalg.norm(xy[STEPS - 1] - xy[0]) > 2.0              # the expert walks
    again = visual_data.navigate_episodes(world, 0, "val", 0, 1)
    val = dataset_file.load_dataset(val_path(files["data"]), world.name, extra=())
    assert np.array_equal(again["observations"], val["observations"])   # deterministic per seed
