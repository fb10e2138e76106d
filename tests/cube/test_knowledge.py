"""The cube knowledge's object-wise objective, in a search tree over real play data."""

import numpy as np

from tests.cube.test_controller import _episodes


def test_a_cube_search_tree_runs_object_wise(single, tmp_path):
    """The PointMaze search tree over a cube world's objective: every candidate row guides one unsolved
    cube (mask on its position only); real data moving the cube to a goal is a valid arriving plan."""
    from cmctd.cube.knowledge import CUBE_GUIDANCE, CubeKnowledge, data_speed
    from cmctd.diffusion.model_server import ModelServer
    from cmctd.diffusion.network import NetConfig
    from cmctd.diffusion.training import TrainConfig, train
    from cmctd.search.tree import SearchSpec, SearchTree

    world, data = single
    states = world.plan_states(_episodes(data, "observations"))
    model = train(states[:1], states[1:], world.name,
                  net_config=NetConfig(state_dim=world.state_dim, grid_dim=0, fourier_period=1.0, plan_tokens=5,
                                       layers=1, d_model=32, ffn=64),
                  train_config=TrainConfig(steps=2, batch=8, val_every=2, val_batch=16, threads=1))
    model.info["speed"] = data_speed(states, world)
    assert 0.01 < model.info["speed"] < 0.05                      # the arm moves 1-3 cm per env step
    knowledge = CubeKnowledge.from_model(world, model)
    # a real stretch of the data in which the cube travels: its end is the goal
    cube = states[0][:, world.cube_dims(0)]
    t0 = int(np.argmax(np.linalg.norm(cube[50:] - cube[:-50], axis=-1) > 0.1))
    real = states[0][t0: t0 + 51]
    goal = tuple(real[-1, world.cube_dims(0)])
    spec = SearchSpec(target=goal, guidance=CUBE_GUIDANCE, tolerance=0.04, budget=3, samples=6, sim_samples=3,
                      max_concat=3, full_horizon=150)
    tree = SearchTree(knowledge, real[0], spec)
    request = tree.objective.request(real[:1], 6)
    assert request.mask[:, world.cube_dims(0)].all() and not request.mask[:, :4].any()
    assert request.hold == knowledge.hold_rule is not None          # sampled under the hold rule
    assert np.allclose(request.targets[:, world.cube_dims(0)], goal)
    scores = tree.objective.score(real[None], request)
    assert scores.valid[0] and scores.arrival[0] > 0 and scores.reward[0] > 0
    teleport = real.copy()
    teleport[25:, world.cube_dims(0)] += 0.2                        # a jump no arm makes
    assert not tree.objective.score(teleport[None], request).valid[0]
    tree.grow(ModelServer(model), np.random.default_rng(0))
    assert tree.expansions == 3 and all(seg.shape[1] == world.state_dim for seg in tree.plans())


def test_no_slide_counts_as_a_move():
    """A cube that reaches its goal sliding along the table, the effector beside it, is no arrival; the
    same move with the cube lifted on the way is one, and a cube at its goal from the start counts."""
    from cmctd.cube.knowledge import LIFT, CubeKnowledge
    from cmctd.cube.world import load_cube_world
    from cmctd.search.tree import SearchSpec

    world = load_cube_world("cube-single")
    knowledge = CubeKnowledge(world, speed=0.03)
    start, goal = np.array([0.40, 0.0, 0.02]), np.array([0.48, 0.0, 0.02])
    objective = knowledge.objective(SearchSpec(target=tuple(goal), guidance=(1.0,), tolerance=0.04))
    t = np.linspace(0.0, 1.0, 41)[:, None]
    cube = start + t * (goal - start)                              # 8 cm along the table, 2 mm per step
    lifted = cube + np.hstack([np.zeros((41, 2)), LIFT * 2 * np.sin(np.pi * t)])
    rows = []
    for path in (cube, lifted, np.repeat(goal[None], 41, axis=0)):
        plan = np.zeros((41, world.state_dim))
        plan[:, :3] = path + [0.0, 0.0, 0.01]                      # the effector at the cube all along
        plan[:, world.cube_dims(0)] = path
        rows.append(plan)
    scores = objective.score(np.stack(rows), objective.request(rows[0][:1], 3))
    slid, carried, there = scores.arrival
    assert slid == -1 and scores.reward[0] == 0
    assert carried >= 0 and scores.reward[1] > 0
    assert there == 0
