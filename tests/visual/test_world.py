"""The Visual PointMaze worlds: frames rendered the project's way."""

import numpy as np

from tests.tiny_visual import NAME

from cmctd.visual.world import load_visual_world


def test_frames_are_rendered_the_project_way_and_show_the_agent_move():
    import mujoco

    world = load_visual_world(NAME)
    env = world.make_env()
    env.reset(seed=0, options=dict(task_id=1))
    u = env.unwrapped
    flags = u.custom_renderer.scene.flags
    assert flags[mujoco.mjtRndFlag.mjRND_SHADOW] == 0 and flags[mujoco.mjtRndFlag.mjRND_REFLECTION] == 0
    first = u.get_ob()
    assert first.shape == (64, 64, 3) and first.dtype == np.uint8
    assert np.array_equal(first, u.get_ob())                       # the same state, the same frame
    for _ in range(15):
        frame, *_ = env.step(np.array([1.0, 0.0]))
    assert (frame != first).any(axis=-1).sum() >= 2               # the agent moved across pixels
    env.close()
