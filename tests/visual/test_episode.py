"""One Visual PointMaze episode: actions at top speed, and a plan that ends at the goal finished on the
goal frame."""

import numpy as np
import pytest

from tests.tiny_visual import NAME


@pytest.mark.parametrize("offset, finishes_on_goal", [(0.5, True), (5.0, False)])
def test_a_plan_that_ends_at_the_goal_is_finished_on_the_goal_frame(tiny, monkeypatch, offset, finishes_on_goal):
    """The controller's last target is the goal frame's own latent when the plan ends within the search's
    tolerance of the goal (by estimated position), and never otherwise."""
    from cmctd.visual.episode import VisualEpisode
    from cmctd.visual.files import load_visual_setup
    from cmctd.pointmaze.world import task_query

    world, files = tiny
    setup = load_visual_setup(NAME, files["planner"], files["vision"], files["knowledge"])
    episode = VisualEpisode(world, task_query(world.world, 1), setup.vision, max_steps=12, seed=0)
    targets = []
    action = setup.vision.action
    monkeypatch.setattr(setup.vision, "action", lambda before, now, after, ahead=1: (
        targets.append(np.asarray(after).copy()), action(before, now, after, ahead))[1])
    end = episode.states[-1].copy()
    end[:2] = episode.target[:2] + [offset, 0.0]
    try:
        episode.follow(np.vstack([episode.states[-1], end]))
    finally:
        episode.close()
    assert targets
    assert any(np.array_equal(t.reshape(-1), episode.target[2:]) for t in targets) == finishes_on_goal


def test_top_speed_keeps_the_direction_and_lets_a_still_action_be():
    from cmctd.visual.episode import top_speed

    assert np.allclose(top_speed(np.array([0.3, -0.1])), [1.0, -1 / 3])
    assert np.allclose(top_speed(np.array([-0.5, 0.5])), [-1.0, 1.0])
    assert np.array_equal(top_speed(np.array([0.01, -0.02])), [0.01, -0.02])
