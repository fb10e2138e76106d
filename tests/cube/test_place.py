"""The place rule: a move's cube is put down on the move's target where the plan first puts it down,
and rests there; plans that do not carry it are left alone."""

import numpy as np
import pytest
import torch

from cmctd.cube.knowledge import CubeKnowledge
from cmctd.cube.reward import LIFT
from cmctd.cube.world import load_cube_world
from cmctd.diffusion.guidance import place_projection
from cmctd.diffusion.request import Place, concat_requests, make_request

PLACE = Place(obj=4, lift=0.02, slide=0.003, rest=0.012)
TARGET = (0.45, 0.10, 0.02)


def _move(t=120):
    """A move-planner plan [7 numbers: effector, gripper, cube]: the cube rests at (0.3, 0, 0.02), is
    lifted 10 cm over steps 20-30, carried 1 cm a step along x over 30-50, put down over 50-60 at
    (0.5, 0, 0.02), then drifts 1 mm a step along y (its increments summing) to the plan's end."""
    f = np.zeros((t + 1, 7))
    s = np.arange(t + 1)
    x = 0.3 + 0.01 * np.clip(s - 30, 0, 20)
    z = 0.02 + 0.01 * np.clip(s - 20, 0, 10) - 0.01 * np.clip(s - 50, 0, 10)
    y = 0.001 * np.clip(s - 60, 0, None)
    f[:, 4:7] = np.stack([x, y, z], axis=1)
    f[:, :3] = f[:, 4:7]
    f[:, 3] = 0.5
    return torch.as_tensor(f, dtype=torch.float32)


def _project(plan, target=TARGET):
    goal = torch.zeros(1, 7)
    goal[0, 4:7] = torch.tensor(target)
    return torch.cat([plan[:1], place_projection(plan[None, 1:], plan[None, 0], goal, PLACE)[0]])


def test_the_first_put_down_lands_on_the_target_and_the_cube_rests_there():
    plan = _move()
    out = _project(plan)
    cube = out[:, 4:7]
    target = torch.tensor(TARGET)
    assert (cube[61:] - target).norm(dim=-1).max() < 1e-5      # put down on the target, no drift after
    assert torch.equal(cube[:21], plan[:21, 4:7])              # before the lift: the cube where it stood
    # the 5 cm offset is faded in along the travel: halfway through the carry, about half of it
    assert abs(float(cube[40, 0] - plan[40, 4]) + 0.025) < 0.01
    assert torch.equal(out[:, :4], plan[:, :4])                # effector and gripper are the plan's own
    # unprojected, the cube would end 6 cm off its put-down: the drift the rule takes out
    assert float((plan[-1, 4:7] - plan[60, 4:7]).norm()) > 0.05


def test_plans_that_never_carry_the_cube_are_unchanged():
    slid = _move()
    slid[:, 6] = 0.02                                        # pushed along the table, never lifted ...
    slid[:, 4] = slid[:, 4] * 0 + 0.3 + 0.0001 * torch.arange(len(slid))   # ... and only creeping
    out = _project(slid)
    assert torch.equal(out, slid)
    still = _move()
    still[:, 4:7] = still[0, 4:7]
    assert torch.equal(_project(still), still)


def test_a_carry_that_never_comes_down_rests_on_the_target_where_it_last_moves():
    plan = _move()
    plan[50:, 4:7] = plan[50, 4:7]                            # held 10 cm up from step 50 on
    out = _project(plan)
    assert (out[50:, 4:7] - torch.tensor(TARGET)).norm(dim=-1).max() < 1e-5


@pytest.mark.parametrize("place", [True, False])
def test_the_move_knowledge_asks_for_the_place_rule_unless_it_is_off(place):
    knowledge = CubeKnowledge(load_cube_world("cube-double"), speed=0.02, place=place)
    rule = knowledge.place_rule(4)
    assert rule == (Place(obj=4, lift=LIFT, slide=knowledge.rules.slide, rest=knowledge.rules.rest) if place else None)


def test_requests_of_one_batch_share_their_place_rule():
    a = make_request(np.zeros((2, 7)), np.zeros(7), 1.0, dim=7, place=PLACE)
    b = make_request(np.ones((1, 7)), np.zeros(7), 1.0, dim=7, place=PLACE)
    assert concat_requests([a, b], 3).place == PLACE
    with pytest.raises(ValueError, match="place"):
        concat_requests([a, make_request(np.ones((1, 7)), np.zeros(7), 1.0, dim=7)], 3)


def test_a_move_request_carries_the_place_rule_on_the_moved_cube_unless_it_is_off():
    from cmctd.cube.moves import MOVED, Move, Workspace
    from cmctd.search.tree import SearchSpec
    world = load_cube_world("cube-double")
    state = np.r_[0.4, 0.0, 0.2, 0.0, 0.35, -0.1, 0.02, 0.5, 0.1, 0.02]
    for place in (True, False):
        knowledge = CubeKnowledge(world, 0.025, workspace=Workspace((0.30, -0.25), (0.55, 0.25), 0.02), place=place)
        objective = knowledge.objective(SearchSpec(target=(0.45, 0.0, 0.02, 0.5, 0.1, 0.02), guidance=(1.0,)))
        request = objective.move_request(state[None], [Move(0, (0.45, 0.0, 0.02), True)], 3)
        assert request.place == (knowledge.place_rule(MOVED.start) if place else None)
        assert (request.place is not None) == place and request.targets[0, MOVED].tolist() == [0.45, 0.0, 0.02]
