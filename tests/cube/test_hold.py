"""The hold rule: while a planned cube moves, the planned effector is drawn onto it (and only then)."""

import numpy as np
import pytest
import torch

from cmctd.cube.world import load_cube_world
from cmctd.cube.knowledge import CubeKnowledge
from cmctd.diffusion.guidance import hold_projection
from cmctd.diffusion.request import Hold, concat_requests, make_request

WORLD = load_cube_world("cube-double")
HOLD = Hold(holder=0, objects=(4, 7), slide=0.003)


def _plan(t=120):
    """A cube-double plan: the effector waits 30 cm away; cube 0 rests, travels 1 cm per step along x
    from step 40 to 80 (nobody holding it), then rests; cube 1 never moves."""
    frames = np.zeros((t + 1, WORLD.state_dim))
    frames[:, :3] = (0.5, 0.3, 0.3)
    frames[:, 3] = 0.5
    x = 0.3 + 0.01 * np.clip(np.arange(t + 1) - 40, 0, 40)
    frames[:, 4:7] = np.stack([x, np.zeros_like(x), np.full_like(x, 0.02)], axis=1)
    frames[:, 7:10] = (0.6, -0.2, 0.02)
    return torch.as_tensor(frames, dtype=torch.float32)


def test_the_effector_is_drawn_onto_the_moving_cube_and_left_alone_elsewhere():
    plan = _plan()
    out = hold_projection(plan[None, 1:], plan[None, 0], HOLD)[0]
    full = torch.cat([plan[:1], out])
    gap = (full[:, :3] - full[:, 4:7]).norm(dim=-1)
    assert gap[55:66].max() < 1e-3                           # mid-move: the effector is at the cube
    assert gap[45:76].max() < 0.05 < (plan[45, :3] - plan[45, 4:7]).norm()
    far = 40 - HOLD.before - int(3 * HOLD.smooth) - 1        # before the grasp's reach: untouched
    assert torch.equal(full[:far], plan[:far])
    assert torch.equal(full[:, 3:], plan[:, 3:])             # gripper and cubes are the plan's own
    # the correction is smoothed: no step of the effector is a jump of the whole 30 cm
    assert (full[1:, :3] - full[:-1, :3]).norm(dim=-1).max() < 0.05


def test_a_plan_without_a_moving_cube_or_with_the_cube_held_is_unchanged():
    still = _plan()
    still[:, 4:7] = still[0, 4:7]
    assert torch.equal(hold_projection(still[None, 1:], still[None, 0], HOLD)[0], still[1:])
    held = _plan()
    held[:, :3] = held[:, 4:7]
    assert torch.allclose(hold_projection(held[None, 1:], held[None, 0], HOLD)[0], held[1:], atol=1e-6)


def test_the_cube_objective_asks_for_the_hold_rule_unless_it_is_off():
    knowledge = CubeKnowledge(WORLD, speed=0.02)
    assert knowledge.hold_rule == Hold(holder=0, objects=(4, 7), slide=knowledge.rules.slide)
    assert CubeKnowledge(WORLD, speed=0.02, hold=False).hold_rule is None


def test_requests_of_one_batch_share_their_hold_rule():
    a = make_request(np.zeros((2, 10)), np.zeros(10), 1.0, dim=10, hold=HOLD)
    b = make_request(np.ones((1, 10)), np.zeros(10), 1.0, dim=10, hold=HOLD)
    assert concat_requests([a, b], 3).hold == HOLD
    with pytest.raises(ValueError, match="hold"):
        concat_requests([a, make_request(np.ones((1, 10)), np.zeros(10), 1.0, dim=10)], 3)
