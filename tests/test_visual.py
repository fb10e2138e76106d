"""Visual PointMaze: frames, the navigate dataset, the vision models, and planning from frames end to end
(tiny data made here: 60-step episodes instead of 1000, models trained a few steps)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from cmctd.artifacts import val_path

from cmctd.pointmaze import dataset as ds
from cmctd.pointmaze import occupancy
from cmctd.visual import data as visual_data
from cmctd.visual import knowledge as visual_knowledge
from cmctd.cluster.cli import main
from cmctd.errors import UserError
from cmctd.visual.vision import load_vision
from cmctd.visual.world import load_visual_world

STEPS = 60
NAME = "visual-pointmaze-medium"


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A tiny dataset (2 + 1 episodes of 60 steps) and the vision, planner and knowledge files trained on
    it through the CLI; every path is explicit (each test has its own CMCTD_HOME)."""
    mp = pytest.MonkeyPatch()
    mp.setattr(visual_data, "EPISODE_STEPS", STEPS)
    mp.setattr(occupancy, "MIN_EPISODES", 1)
    mp.setattr(visual_knowledge, "MIN_CONNECTED", 0.0)
    torch.set_num_threads(1)
    world = load_visual_world(NAME)
    root = tmp_path_factory.mktemp("visual")
    data = root / f"{world.dataset_name}.npz"
    ds.save_dataset(data, visual_data.navigate_episodes(world, 0, "train", 0, 2), world.name)
    ds.save_dataset(val_path(data), visual_data.navigate_episodes(world, 0, "val", 0, 1), world.name)
    vision, planner = root / "vision.pt", root / "planner.pt"
    assert main(["train-vision", "--env", NAME, "--dataset", str(data), "--vae-steps", "3", "--head-steps", "3",
                 "--reach", "4", "--threads", "1", "--out", str(vision)]) == 0
    assert main(["train", "--env", NAME, "--dataset", str(data), "--vision", str(vision), "--steps", "2",
                 "--batch", "8", "--d-model", "32", "--layers", "1", "--horizon", "20", "--threads", "1",
                 "--out", str(planner)]) == 0
    files = {"data": data, "vision": vision, "planner": planner, "knowledge": root / f"{NAME}-knowledge.npz",
             "root": root, "graph": root / "graph.msgpack"}
    assert main(["build-graph", "--env", NAME, "--vision", str(vision), "--checkpoint", str(planner),
                 "--knowledge-file", str(files["knowledge"]), "--backend", "inprocess", "--edge-iterations", "2",
                 "--samples", "4", "--pairs", "all", "--out", str(files["graph"])]) == 0
    yield world, files
    mp.undo()


def _flags(files):
    return ["--env", NAME, "--vision", str(files["vision"]), "--checkpoint", str(files["planner"]),
            "--knowledge-file", str(files["knowledge"])]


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


def test_navigate_episodes_follow_the_layout_and_load_through_ogbench(tiny):
    import ogbench.utils

    world, files = tiny
    d = ogbench.utils.load_dataset(str(files["data"]), ob_dtype=np.uint8, compact_dataset=True, add_info=True)
    assert d["observations"].shape == (2 * STEPS, 64, 64, 3) and d["observations"].dtype == np.uint8
    assert d["actions"].shape == (2 * STEPS, 2) and np.abs(d["actions"]).max() <= 1.0
    ours = ds.load_dataset(files["data"], world.name, extra=())
    assert np.flatnonzero(ours["terminals"]).tolist() == [STEPS - 1, 2 * STEPS - 1]
    xy = d["qpos"][:, :2]
    assert (world.world.geometry.wall_clearance(xy) > 0).all()
    assert np.linalg.norm(xy[STEPS - 1] - xy[0]) > 2.0              # the expert walks
    again = visual_data.navigate_episodes(world, 0, "val", 0, 1)
    val = ds.load_dataset(val_path(files["data"]), world.name, extra=())
    assert np.array_equal(again["observations"], val["observations"])   # deterministic per seed


def test_vision_checkpoint_round_trips_and_reports_validation_errors(tiny):
    world, files = tiny
    v = load_vision(files["vision"], NAME)
    frames = ds.load_dataset(files["data"], NAME, extra=())["observations"][:5]
    states = v.states(frames)
    assert states.shape == (5, 10) and np.isfinite(states).all()
    assert np.allclose(states[:, :2], v.position(states[:, 2:]))
    assert v.decode(states[:, 2:]).shape == (5, 64, 64, 3)
    assert v.action(states[:, 2:], states[:, 2:], states[:, 2:], 3).shape == (5, 2)
    assert v.reach == 4
    for key in ("val_recon_mse", "val_position_error_median", "val_action_mse_ahead1", "val_action_mse_ahead4"):
        assert key in v.info
    with pytest.raises(UserError, match="not 'visual-pointmaze-large'"):
        load_vision(files["vision"], "visual-pointmaze-large")
    broken = files["root"] / "broken.pt"
    broken.write_bytes(files["vision"].read_bytes()[:1000])
    with pytest.raises(UserError, match="damaged"):
        load_vision(broken, NAME)


def test_eval_plans_from_frames_end_to_end(tiny, tmp_path):
    world, files = tiny
    out = tmp_path / "eval"
    code = main(["eval", *_flags(files), "--planner", "online,replan", "--tasks", "1", "--seeds", "0",
                 "--max-steps", "12", "--budget", "2", "--samples", "4", "--out", str(out)])
    assert code == 0
    res = json.loads((out / "results.json").read_text())
    assert [s["planner"] for s in res["summaries"]] == ["online", "replan"]
    assert all(r["steps"] > 0 and "success" in r for r in res["runs"])
    assert res["vision_checkpoint"] and res["knowledge_detail"]["state_dim"] == 10
    assert len(list(out.glob("*.png"))) == 2


def test_visual_graph_composers_plan_from_frames_over_the_vision_s_waypoints(tiny, tmp_path):
    """`train --env` wrote the waypoints beside the knowledge file: 3 whole states of its vision checkpoint;
    `build-graph --env` grew the Preplan graph over them (plans of states); eval runs both graph composers."""
    from cmctd.search import graph_file

    world, files = tiny
    record = json.loads((files["root"] / f"{NAME}-waypoints.json").read_text())
    assert record["vision"] == load_vision(files["vision"], NAME).content_hash
    assert np.asarray(record["waypoints"]).shape == (3, 10)
    graph = graph_file.read(files["graph"], NAME)
    assert graph.complete and len(graph.pairs) == 3 and graph.waypoints.shape == (3, 10)
    assert all(e.plan.shape[1] == 10 for e in graph.edges())
    out = tmp_path / "eval"
    code = main(["eval", *_flags(files), "--planner", "distributed,preplan", "--graph", str(files["graph"]),
                 "--backend", "inprocess", "--tree-iterations", "2", "--query-iterations", "2", "--tasks", "1",
                 "--seeds", "0", "--max-steps", "12", "--samples", "4", "--out", str(out)])
    assert code == 0
    res = json.loads((out / "results.json").read_text())
    assert [s["planner"] for s in res["summaries"]] == ["distributed", "preplan"]
    assert all(r["steps"] > 0 and r["stats"]["trees"] >= 1 for r in res["runs"])
    dc = res["runs"][0]["stats"]
    assert dc["trees"] == 4 and dc["searches"] >= 1          # the agent's state + 3 waypoints


def test_another_vision_s_waypoints_are_refused(tiny, tmp_path, capsys):
    world, files = tiny
    other = tmp_path / "other"
    other.mkdir()
    record = json.loads((files["root"] / f"{NAME}-waypoints.json").read_text())
    (other / f"{NAME}-waypoints.json").write_text(json.dumps({**record, "vision": "0" * 64}))
    (other / f"{NAME}-knowledge.npz").write_bytes(files["knowledge"].read_bytes())
    flags = [*_flags(files)[:-1], str(other / f"{NAME}-knowledge.npz")]
    code = main(["eval", *flags, "--planner", "distributed", "--backend", "inprocess", "--tasks", "1", "--seeds", "0",
                 "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "vision checkpoint 000000000000" in err[0], err


@pytest.mark.parametrize("name", ["online", "distributed", "preplan"])
def test_a_visual_planner_never_reads_the_map(tiny, monkeypatch, name):
    """The same seed plans the same from the same frames when the world's map is poisoned (a read of it
    fails)."""
    from test_knowledge import poisoned

    from cmctd.cluster.composers import RuntimeOptions, make_visual_composer
    from cmctd.planning.registry import PlannerSettings
    from cmctd.runtime.graph_search import SearchSettings
    from cmctd.visual.world import VisualWorld
    from cmctd.visual.episode import VisualEpisode
    from cmctd.visual.planners import load_visual_setup
    from cmctd.pointmaze.world import task_query

    world, files = tiny
    setup = load_visual_setup(NAME, files["planner"], files["vision"], files["knowledge"])
    query = task_query(world.world, 1)
    few = SearchSettings(iterations=2, per_call=1)
    options = RuntimeOptions(backend="inprocess", graph=files["graph"], dc=few, query=few)

    def plans():
        planner = make_visual_composer(name, setup, PlannerSettings(budget=2, samples=4), options)
        episode = VisualEpisode(world, query, setup.vision, max_steps=8, seed=0)
        planner.solve(episode, np.random.default_rng(0))
        episode.close()
        return episode.plans

    before = plans()
    blind = poisoned(world.world)                     # any read of its map fails the test
    monkeypatch.setattr(VisualWorld, "world", property(lambda self: blind))
    after = plans()
    assert len(before) == len(after) and all(np.array_equal(a, b) for a, b in zip(before, after))


def test_bad_visual_input_is_one_error_line(tiny, tmp_path, capsys):
    from cmctd.diffusion.model import shipped_checkpoint

    world, files = tiny
    flags = _flags(files)
    cases = [
        # a PointMaze planner for the visual env, and the visual planner for PointMaze
        [*flags[:4], "--checkpoint", str(shipped_checkpoint("medium")), "--knowledge-file", str(files["knowledge"])],
        ["--maze", "medium", "--checkpoint", str(files["planner"])],
        # a planner checkpoint named as the vision checkpoint
        ["--env", NAME, "--vision", str(files["planner"]), "--checkpoint", str(files["planner"])],
        [*flags, "--knowledge", "map"],
        [*flags, "--planner", "distributed-nonsense"],
    ]
    for extra in cases:
        code = main(["eval", *extra, "--planner" if "--planner" not in extra else "--seeds",
                     "online" if "--planner" not in extra else "0", "--tasks", "1", "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and err[0].startswith("error:"), (extra, err)
    env = dict(os.environ, MUJOCO_GL="osmesa")
    r = subprocess.run([sys.executable, "-m", "cmctd.cluster.cli", "dataset", "--env", NAME, "--out",
                        str(tmp_path / "d.npz")], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "MUJOCO_GL=egl" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_train_vision_init_keeps_the_vae_and_retrains_the_heads(tiny, tmp_path):
    world, files = tiny
    out = tmp_path / "heads.pt"
    assert main(["train-vision", "--env", NAME, "--dataset", str(files["data"]), "--init", str(files["vision"]),
                 "--head-steps", "2", "--reach", "2", "--threads", "1", "--out", str(out)]) == 0
    old, new = load_vision(files["vision"], NAME), load_vision(out, NAME)
    assert all(torch.equal(a, b) for a, b in zip(old.vae.state_dict().values(), new.vae.state_dict().values()))
    assert new.reach == 2 and new.info["vae_from"] == old.content_hash
    assert not torch.equal(old.inverse[0].weight, new.inverse[0].weight)


def test_visual_distributed_composer_plans_the_same_on_both_back_ends(tiny):
    """Tree actors, coordinator and a model-server actor built from the visual planner's files (an
    embedded single-node Ray) find the in-process plan for the same seed."""
    pytest.importorskip("ray")
    from cmctd.cluster.composers import RuntimeOptions, make_visual_composer
    from cmctd.planning.registry import PlannerSettings
    from cmctd.runtime.graph_search import SearchSettings
    from cmctd.visual.episode import VisualEpisode
    from cmctd.visual.planners import load_visual_setup
    from cmctd.pointmaze.world import task_query

    world, files = tiny
    setup = load_visual_setup(NAME, files["planner"], files["vision"], files["knowledge"])
    query = task_query(world.world, 1)
    plans = {}
    for backend in ("inprocess", "ray"):
        options = RuntimeOptions(backend=backend, dc=SearchSettings(iterations=2, per_call=1))
        planner = make_visual_composer("distributed", setup, PlannerSettings(samples=4), options)
        episode = VisualEpisode(world, query, setup.vision, max_steps=6, seed=0)
        try:
            planner.prepare()
            stats = planner.solve(episode, np.random.default_rng(0)).stats
            if backend == "ray":
                assert "ray" in planner.runtime_summary()["runtime"].lower()
        finally:
            planner.close()
            episode.close()
        plans[backend] = (episode.plans, stats["expansions"])
    (local, k_local), (remote, k_remote) = plans["inprocess"], plans["ray"]
    assert len(local) == len(remote) > 0 and all(np.array_equal(a, b) for a, b in zip(local, remote))
    assert k_local == k_remote > 0


@pytest.mark.parametrize("offset, finishes_on_goal", [(0.5, True), (5.0, False)])
def test_a_plan_that_ends_at_the_goal_is_finished_on_the_goal_frame(tiny, monkeypatch, offset, finishes_on_goal):
    """The controller's last target is the goal frame's own latent when the plan ends within the search's
    tolerance of the goal (by estimated position), and never otherwise."""
    from cmctd.visual.episode import VisualEpisode
    from cmctd.visual.planners import load_visual_setup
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


def test_inverse_only_keeps_the_planned_states_so_the_planner_and_waypoints_serve_it(tiny, tmp_path):
    """`train-vision --init V --inverse-only --reach 1` (the paper's one-step controller) keeps V's VAE
    and estimator: same planned states (`states_key`), so V's planner, knowledge and waypoints load with
    it; a full head retrain (`--init` alone) gives other states, and V's planner refuses it."""
    from cmctd.visual.planners import load_visual_setup

    world, files = tiny
    one, heads = tmp_path / "one.pt", tmp_path / "heads.pt"
    assert main(["train-vision", "--env", NAME, "--dataset", str(files["data"]), "--init", str(files["vision"]),
                 "--inverse-only", "--head-steps", "2", "--reach", "1", "--threads", "1", "--out", str(one)]) == 0
    old, new = load_vision(files["vision"], NAME), load_vision(one, NAME)
    assert new.reach == 1 and new.content_hash != old.content_hash and new.states_key == old.content_hash
    frames = np.load(files["data"])["observations"][:5]
    assert np.array_equal(new.states(frames), old.states(frames))
    setup = load_visual_setup(NAME, files["planner"], one, files["knowledge"])
    assert setup.vision.reach == 1
    from cmctd.visual.files import load_visual_waypoints
    assert load_visual_waypoints(world, setup.vision, files["knowledge"]).shape == (3, 10)
    assert main(["train-vision", "--env", NAME, "--dataset", str(files["data"]), "--init", str(files["vision"]),
                 "--head-steps", "2", "--threads", "1", "--out", str(heads)]) == 0
    with pytest.raises(UserError, match="trained on the latents"):
        load_visual_setup(NAME, files["planner"], heads, files["knowledge"])
