"""The diffusion planner on a tiny model: training, checkpoints, sampling, guidance, reward."""

import numpy as np
import pytest
import torch

from cmctd.errors import UserError
from cmctd.diffusion.model import load_checkpoint, save_checkpoint, shipped_checkpoint
from cmctd.pointmaze.reward import score_plans
from cmctd.search.reward import best_of
from cmctd.diffusion.sampling import sample
from cmctd.diffusion.schedule import DDIMSchedule
from cmctd.pointmaze.world import MAZES, load_world


def test_training_records_validation_and_shapes(tiny_model):
    assert [s for s, _ in tiny_model.info["val_loss"]] == [15, 30]
    assert np.isfinite(tiny_model.info["final_val_loss"])
    starts = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]])
    plans = sample(tiny_model, starts, [20.0, 20.0], [0.0, 1.0, 2.0], rng=np.random.default_rng(0))
    assert plans.shape == (3, tiny_model.horizon + 1, 2)
    assert np.allclose(plans[:, 0], starts)


def test_sampling_is_deterministic_per_seed_and_rows_independent(tiny_model):
    starts = np.array([[0.0, 0.0], [4.0, 4.0]])
    a = sample(tiny_model, starts, [20.0, 20.0], 1.0, rng=np.random.default_rng(5), steps=6)
    b = sample(tiny_model, starts, [20.0, 20.0], 1.0, rng=np.random.default_rng(5), steps=6)
    c = sample(tiny_model, starts, [20.0, 20.0], 1.0, rng=np.random.default_rng(6), steps=6)
    assert np.array_equal(a, b) and not np.allclose(a, c)
    # a row's result depends only on its own inputs and noise, not on the rows beside it
    from cmctd.diffusion.request import make_request
    from cmctd.diffusion.sampling import denoise, draw_noise
    noise = draw_noise(tiny_model, 2, np.random.default_rng(9))
    both = denoise(tiny_model, make_request(starts, [20.0, 20.0], [0.0, 2.0], ["goal", "position"]), noise, 6)
    one = denoise(tiny_model, make_request(starts[1:], [20.0, 20.0], [2.0], ["position"]), noise[1:], 6)
    assert np.allclose(both[1], one[0], atol=1e-5)


def test_larger_guidance_ends_closer_to_target(tiny_model):
    starts = np.zeros((40, 2))
    target = np.array([8.0, 0.0])
    dist = {}
    for scale in (0.0, 4.0):
        plans = sample(tiny_model, starts, target, scale, rng=np.random.default_rng(1), steps=8)
        dist[scale] = np.linalg.norm(plans[:, -1] - target, axis=-1).mean()
    assert dist[4.0] < dist[0.0] - 1.0
    pos = sample(tiny_model, starts, target, 4.0, "position", rng=np.random.default_rng(1), steps=8)
    free = sample(tiny_model, starts, target, 0.0, "position", rng=np.random.default_rng(1), steps=8)
    closest = lambda p: np.linalg.norm(p - target, axis=-1).min(axis=1).mean()  # noqa: E731
    assert closest(pos) < closest(free)


def test_history_conditions_the_stitched_plan(tiny_model):
    # a parent moving right at top speed: its tail is the history of the child
    parent = np.stack([np.linspace(-2.0, 0.0, 11), np.zeros(11)], axis=-1)
    child = sample(tiny_model, [[0.0, 0.0]], [8.0, 0.0], 0.0, rng=np.random.default_rng(3),
                   history=parent[None], steps=6)
    root = sample(tiny_model, [[0.0, 0.0]], [8.0, 0.0], 0.0, rng=np.random.default_rng(3), steps=6)
    assert np.allclose(child[0, 0], parent[-1])
    assert not np.allclose(child, root)


def test_states_of_any_dimension_train_sample_and_round_trip(tmp_path):
    """The same network, trainer and sampler over 6-number states without a map grid (two cubes' xyz)."""
    from cmctd.diffusion.network import NetConfig
    from cmctd.diffusion.training import TrainConfig, train

    rng = np.random.default_rng(0)
    episodes = np.cumsum(rng.normal(0, 0.05, (12, 120, 6)), axis=1)
    config = NetConfig(state_dim=6, grid_dim=0, fourier_period=4.0, plan_tokens=5, layers=1, d_model=32, ffn=64)
    model = train(episodes[:10], episodes[10:], "cube-double", net_config=config,
                  train_config=TrainConfig(steps=4, batch=8, val_every=4, val_batch=16, threads=1))
    assert not any("grid" in k for k in model.net.state_dict())
    starts, targets = episodes[:3, 0], episodes[:3, -1]
    plans = sample(model, starts, targets, [0.0, 1.0, 2.0], rng=np.random.default_rng(1), limit=0.05)
    assert plans.shape == (3, model.horizon + 1, 6) and np.allclose(plans[:, 0], starts)
    assert np.abs(np.diff(plans, axis=1)).max() <= 0.05 + 1e-5               # the speed bound, per axis
    history = episodes[:3, :15]
    stitched = sample(model, history[:, -1], targets, 1.0, rng=np.random.default_rng(1), history=history)
    assert stitched.shape == plans.shape
    save_checkpoint(model, tmp_path / "c.pt")
    back = load_checkpoint(tmp_path / "c.pt", "cube-double")
    assert back.config == config
    assert np.array_equal(sample(back, starts, targets, 1.0, rng=np.random.default_rng(2)),
                          sample(model, starts, targets, 1.0, rng=np.random.default_rng(2)))


def test_offset_features_see_relative_positions_and_extend_a_trained_network(tmp_path):
    """Cube networks see each cube's offset from the effector: moving both together leaves those inputs
    unchanged, moving one changes them; a network extended with them starts as the old function, and a
    checkpoint keeps them."""
    from dataclasses import replace

    from cmctd.cube.world import load_cube_world
    from cmctd.diffusion.network import Denoiser, NetConfig
    from cmctd.diffusion.training import TrainConfig, init_mismatch, train

    world = load_cube_world("cube-double")
    plain = NetConfig(state_dim=world.state_dim, grid_dim=0, fourier_period=1.0, plan_tokens=3, layers=1,
                      d_model=32, ffn=64)
    config = replace(plain, offsets=world.offset_pairs)
    assert world.offset_pairs == ((4, 0), (7, 0), (4, 7))
    net = Denoiser(config)
    world_frames = torch.rand(2, config.tokens, config.frame_stack, world.state_dim)
    shifted = world_frames.clone()
    for a in (0, 4, 7):                                   # the effector and both cubes, by the same vector
        shifted[..., a:a + 3] += torch.tensor([0.05, -0.1, 0.02])
    assert torch.allclose(net.offset_features(world_frames), net.offset_features(shifted), atol=1e-5)
    moved = world_frames.clone()
    moved[..., 4:7] += 0.03                               # one cube relative to the rest
    assert not torch.allclose(net.offset_features(world_frames), net.offset_features(moved), atol=1e-3)

    old = Denoiser(plain).eval()
    assert config.extends(plain) and not plain.extends(config) and init_mismatch(plain, config) is None
    assert init_mismatch(plain, replace(config, layers=2)) is not None
    net.load_extended(old.state_dict(), plain)
    x = torch.randn(2, config.tokens, config.frame_stack * world.state_dim)
    levels, start = torch.randint(0, 100, (2, config.tokens)), torch.randn(2, world.state_dim)
    with torch.no_grad():
        assert torch.allclose(net.eval()(x, levels, start, world_frames), old(x, levels, start, world_frames),
                              atol=1e-5)
    episodes = np.cumsum(np.random.default_rng(0).normal(0, 0.01, (4, 60, world.state_dim)), axis=1) + 0.3
    model = train(episodes[:3], episodes[3:], world.name, net_config=config,
                  train_config=TrainConfig(steps=2, batch=4, val_every=2, val_batch=4, threads=1))
    save_checkpoint(model, tmp_path / "c.pt")
    assert load_checkpoint(tmp_path / "c.pt", world.name).config.offsets == world.offset_pairs


def test_training_windows_start_at_resets_as_often_as_asked():
    """`first_frame`: that fraction of windows has s0 = an episode's first state (no real history)."""
    from cmctd.diffusion.network import NetConfig
    from cmctd.diffusion.training import WindowSampler

    episodes = np.random.default_rng(0).normal(size=(5, 300, 3))
    config = NetConfig(state_dim=3, grid_dim=0, plan_tokens=5)
    for fraction in (0.0, 0.3, 1.0):
        frames, full, s0 = WindowSampler(episodes, config, fraction).draw(np.random.default_rng(1), 4000)
        at_reset = (s0[:, None] == episodes[:, 0][None]).all(-1).any(-1)
        assert abs(at_reset.mean() - fraction) < 0.03 and not full[at_reset].any()


def test_object_wise_guidance_pulls_only_the_masked_numbers():
    from cmctd.diffusion.guidance import ascent_direction
    from cmctd.diffusion.request import concat_requests, make_request

    frames = torch.randn(3, 7, 6)
    targets = torch.randn(3, 6)
    mask = torch.zeros(3, 6)
    mask[:, 3:] = 1.0                                            # the second "cube" only
    kinds = torch.zeros(3, dtype=torch.long)
    d = ascent_direction(frames, targets, kinds, mask)
    assert torch.all(d[..., :3] == 0)
    assert torch.allclose(d[..., 3:].norm(dim=-1), torch.ones(3, 7))
    assert torch.allclose(ascent_direction(frames, targets, kinds, torch.ones(3, 6)), ascent_direction(frames, targets, kinds))
    masked = make_request(np.zeros((2, 6)), np.ones(6), 1.0, dim=6, mask=[0, 0, 0, 1, 1, 1])
    plain = make_request(np.zeros((1, 6)), np.ones(6), 1.0, dim=6)
    both = concat_requests([plain, masked], frames=11)
    assert both.mask.tolist() == [[1] * 6, [0, 0, 0, 1, 1, 1], [0, 0, 0, 1, 1, 1]]
    assert concat_requests([plain, plain], frames=11).mask is None


def test_without_the_final_push_the_plan_is_the_denoisers_own_last_prediction(tiny_model):
    """With `final_push` off, guidance leaves the last level alone (no straight shift the denoiser never
    corrects) but pushes as far in all: its share goes to the levels before."""
    import dataclasses

    from cmctd.diffusion.request import concat_requests, make_request
    from cmctd.diffusion.sampling import denoise, draw_noise, guidance_pushes

    outputs = []

    def recording(*args):
        out = tiny_model.net(*args)
        outputs.append(out[:, 1:])
        return out

    model = dataclasses.replace(tiny_model)
    model.net = recording
    model.net.config = tiny_model.config
    starts = np.zeros((2, 2))
    noise = draw_noise(tiny_model, 2, np.random.default_rng(4))
    h, b = tiny_model.horizon, 2

    def last_prediction():
        return model.norm.plan_frames(outputs[-1].reshape(b, h, 2), torch.as_tensor(starts, dtype=torch.float32)).numpy()

    quiet = denoise(model, make_request(starts, [8.0, 0.0], 2.0, final_push=False), noise, 6)
    assert np.allclose(quiet[:, 1:], last_prediction(), atol=1e-4)
    pushed = denoise(model, make_request(starts, [8.0, 0.0], 2.0), noise, 6)
    assert not np.allclose(pushed[:, 1:], last_prediction(), atol=1e-2)
    # the same total push per pass, either way; each row keeps its own rule in a shared batch
    totals = torch.tensor([20.0, 20.0])
    split = guidance_pushes(totals, 6, torch.tensor([True, False]))
    assert torch.allclose(split.sum(1), totals) and split[1, -1] == 0 and torch.allclose(split[0], torch.full((6,), 20 / 6))
    both = concat_requests([make_request(starts[:1], [8.0, 0.0], 2.0),
                            make_request(starts[1:], [8.0, 0.0], 2.0, final_push=False)], frames=6)
    mixed = denoise(tiny_model, both, noise, 6)
    assert np.allclose(mixed[0], pushed[0], atol=1e-5) and np.allclose(mixed[1], quiet[1], atol=1e-5)


def test_jumpy_schedule_skips_levels():
    full = DDIMSchedule(20).levels
    jumpy = DDIMSchedule(20, jump=4).levels
    assert len(full) == 20 and full[0] == 999 and jumpy == full[::4]
    with pytest.raises(ValueError):
        DDIMSchedule(0)


def test_reward_zero_through_wall_and_time_discounted():
    g = load_world("medium").geometry
    a, b = g.ij_to_xy((1, 1)), g.ij_to_xy((1, 2))
    t = np.linspace(0, 1, 21)[:, None]
    clean = a + t * (b - a)                                   # along free cells, 0.2 per step
    wall = g.ij_to_xy((2, 2)) + t * (g.ij_to_xy((2, 4)) - g.ij_to_xy((2, 2)))  # through the block (2, 3)
    jumpy = clean.copy()
    jumpy[5] += [0.0, 1.5]
    from cmctd.pointmaze.knowledge import from_geometry

    s = score_plans(from_geometry(g), np.stack([clean, wall, jumpy]), np.stack([b, g.ij_to_xy((2, 4)), b]))
    assert s.valid.tolist() == [True, False, False]
    assert s.reward[1] == 0.0 and s.reward[2] == 0.0
    first = int(np.argmax(np.linalg.norm(clean - b, axis=-1) <= 1.0))
    assert s.reward[0] == pytest.approx((20 - first) / 20)
    assert best_of(s) == 0


def test_checkpoint_roundtrip_and_bad_files(tiny_model, tmp_path):
    path = tmp_path / "m.pt"
    digest = save_checkpoint(tiny_model, path)
    back = load_checkpoint(path, "medium")
    assert back.content_hash == digest and back.config == tiny_model.config
    x = sample(tiny_model, [[0.0, 0.0]], [8.0, 0.0], 1.0, rng=np.random.default_rng(0), steps=4)
    y = sample(back, [[0.0, 0.0]], [8.0, 0.0], 1.0, rng=np.random.default_rng(0), steps=4)
    assert np.array_equal(x, y)
    with pytest.raises(UserError, match="trained on maze 'medium'"):
        load_checkpoint(path, "giant")
    with pytest.raises(UserError, match="does not exist"):
        load_checkpoint(tmp_path / "nope.pt", "medium")
    truncated = tmp_path / "t.pt"
    truncated.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    with pytest.raises(UserError, match="cannot read checkpoint"):
        load_checkpoint(truncated, "medium")
    # flip bytes inside the weights: the content hash catches it
    raw = bytearray(path.read_bytes())
    blob = torch.load(path, weights_only=True)
    w = blob["state"]["out.weight"].numpy().tobytes()
    at = bytes(raw).find(w[:64])
    assert at > 0
    raw[at + 8: at + 16] = b"\x00\x00\x80\x7f" * 2
    tampered = tmp_path / "x.pt"
    tampered.write_bytes(bytes(raw))
    with pytest.raises(UserError, match="content hash"):
        load_checkpoint(tampered, "medium")


@pytest.mark.parametrize("maze", MAZES)
def test_shipped_checkpoints_load(maze):
    model = load_checkpoint(shipped_checkpoint(maze), maze)
    assert model.maze == maze and model.horizon == 100
    assert shipped_checkpoint(maze).stat().st_size <= 10 * 2**20
    plans = sample(model, [load_world(maze).geometry.ij_to_xy((1, 1))], [0.0, 0.0], 1.0,
                   rng=np.random.default_rng(0), steps=4)
    assert plans.shape == (1, 101, 2) and np.isfinite(plans).all()


def test_a_goal_conditioned_network_is_told_its_windows_last_frame_and_the_requests_target():
    """`goal_dims` (the cube move planner): training gives the network those numbers of the window's last
    frame, sampling the request's target; a warm start from the network without it is the same function."""
    from dataclasses import replace

    from cmctd.diffusion.model import Normalizer, PlannerModel
    from cmctd.diffusion.network import Denoiser, NetConfig
    from cmctd.diffusion.request import make_request
    from cmctd.diffusion.sampling import denoise, draw_noise
    from cmctd.diffusion.training import TrainConfig, Trainer, init_mismatch

    plain = NetConfig(state_dim=7, grid_dim=0, fourier_period=1.0, plan_tokens=3, layers=1, d_model=32, ffn=64)
    config = replace(plain, goal_dims=(4, 5, 6))
    assert config.extends(plain) and not plain.extends(config) and init_mismatch(plain, config) is None
    old = Denoiser(plain).eval()
    net = Denoiser(config)
    net.load_extended(old.state_dict(), plain)
    x = torch.randn(2, config.tokens, config.frame_stack * 7)
    levels, start = torch.randint(0, 100, (2, config.tokens)), torch.randn(2, 7)
    frames = torch.rand(2, config.tokens, config.frame_stack, 7)
    with torch.no_grad():
        assert torch.allclose(net.eval()(x, levels, start, frames, torch.rand(2, 3)), old(x, levels, start, frames))
    with pytest.raises(ValueError, match="goal-conditioned"):
        net(x, levels, start, frames)

    episodes = np.cumsum(np.random.default_rng(0).normal(0, 0.01, (4, 60, 7)), axis=1)
    trainer = Trainer(episodes[:3], episodes[3:], config, TrainConfig(steps=2, batch=4, val_batch=4, threads=1), "t")
    rng = np.random.default_rng(3)
    drawn, _, _ = trainer.sampler.draw(np.random.default_rng(3), 4)
    *_, goal, _ = trainer._batch(trainer.sampler, rng, torch.Generator().manual_seed(0), 4)
    assert torch.allclose(goal, torch.as_tensor(drawn[:, -1, 4:7], dtype=torch.float32))

    torch.nn.init.normal_(net.goal[2].weight)                 # a network that reads its goal
    model = PlannerModel(net.eval(), Normalizer(np.zeros(7), np.ones(7), np.full(7, 0.01)), "t")
    starts = np.zeros((2, 7))
    targets = starts.copy()
    targets[1, 4:7] = 0.2                                     # two rows, two targets, no guidance
    request = make_request(starts, targets, 0.0, "goal", dim=7)
    noise = draw_noise(model, 1, np.random.default_rng(0)).repeat(2, 1, 1)
    plans = denoise(model, request, noise, steps=4)
    assert not np.allclose(plans[0], plans[1])
    same = denoise(model, make_request(starts, np.repeat(targets[:1], 2, axis=0), 0.0, "goal", dim=7), noise, steps=4)
    assert np.allclose(same[0], same[1])
