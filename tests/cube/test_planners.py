"""The planners on a cube task end to end: a tiny cube model, the controller, MuJoCo."""

from tests.cube.test_controller import _episodes

from cmctd.planning.goal_controller import ControllerTraining, train_controller


def test_online_composer_and_replan_run_a_cube_task_end_to_end(single):
    """One planning call end to end on a tiny cube model: the Online Composer's tree and the Replan
    baseline over the object-wise objective, executed by the controller in MuJoCo."""
    from cmctd.cube.knowledge import CUBE_GUIDANCE, CubeKnowledge, data_speed
    from cmctd.cube.family import FAMILY
    from cmctd.planning.evaluation import run_item
    from cmctd.planning.family import PlannerDefaults, Setup
    from cmctd.diffusion.model_server import ModelServer
    from cmctd.diffusion.network import NetConfig
    from cmctd.planning.online import OnlineComposer
    from cmctd.planning.replan import ReplanPlanner
    from cmctd.diffusion.training import TrainConfig, train
    from cmctd.search.tree import SearchSpec

    world, data = single
    eps, acts = _episodes(data, "observations"), _episodes(data, "actions")
    states = world.plan_states(eps)
    model = train(states[:1], states[1:], world.name,
                  net_config=NetConfig(state_dim=world.state_dim, grid_dim=0, fourier_period=1.0, plan_tokens=5,
                                       layers=1, d_model=32, ffn=64),
                  train_config=TrainConfig(steps=2, batch=8, val_every=2, val_batch=16, threads=1))
    model.info["speed"] = data_speed(states, world)
    knowledge = CubeKnowledge.from_model(world, model)
    controller = train_controller(world, eps[:1], acts[:1], eps[1:], acts[1:],
                                  training=ControllerTraining(steps=5, batch=32, threads=1))
    spec = SearchSpec(target=(0.0, 0.0, 0.0), guidance=CUBE_GUIDANCE, tolerance=0.04, budget=2, samples=6,
                      sim_samples=3, max_concat=2, full_horizon=100)
    setup = Setup(FAMILY, world.name, world, model, knowledge, PlannerDefaults(guidance=CUBE_GUIDANCE),
                  extras={"controller": controller})
    online = OnlineComposer(ModelServer(model), spec, knowledge)
    run = run_item(setup, 2, online, seed=0, max_steps=60)
    assert run.result.planner == "online" and run.result.stats["expansions"] == 2
    assert 0 < run.result.steps <= 60 and run.result.physical_min == 0
    replan = ReplanPlanner(model, knowledge, samples=3, scales=CUBE_GUIDANCE, tolerance=0.04, execute=20)
    run = run_item(setup, 2, replan, seed=0, max_steps=40)
    assert run.result.steps == 40 and run.result.stats["rounds"] >= 2      # rounds of <= 20 steps (a lost cube ends one early)
