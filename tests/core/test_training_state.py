"""Training is a resumable command: an interrupted run goes on from its saved state to the weights of an
uninterrupted one; a state of another run, or a damaged one, is refused."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from cmctd.diffusion import training
from cmctd.diffusion.network import NetConfig
from cmctd.diffusion.training import TrainConfig, train
from cmctd.diffusion.training_state import state_path
from cmctd.errors import UserError

NET = NetConfig(frame_stack=2, plan_tokens=2, d_model=16, layers=1, heads=2, ffn=32, extent=(0.0, 0.0, 4.0, 4.0))
STEPS = 8


def episodes(seed: int, n: int = 6) -> np.ndarray:
    return np.cumsum(np.random.default_rng(seed).normal(0, 0.1, (n, 12, 2)), axis=1) + 2.0


def run(resume=None, stop_at=None, config=TrainConfig(steps=STEPS, batch=8, warmup=2, val_every=4, val_batch=16,
                                                      threads=1)):
    def on_step(step, loss, val):
        if step == stop_at:
            raise KeyboardInterrupt
    return train(episodes(0), episodes(1, 3), "medium", net_config=NET, train_config=config, on_step=on_step,
                 resume=resume)


def weights(model):
    return {k: v.clone() for k, v in model.net.state_dict().items()}


def test_an_interrupted_training_goes_on_to_the_uninterrupted_weights(tmp_path, monkeypatch):
    monkeypatch.setattr(training, "SAVE_EVERY", 2)
    whole = weights(run())
    resume = state_path(tmp_path / "m.pt")
    with pytest.raises(KeyboardInterrupt):
        run(resume, stop_at=5)                         # saved at step 4 and when interrupted at 5
    assert resume.is_file()
    model = run(resume)
    got = weights(model)
    assert got.keys() == whole.keys() and all(torch.equal(got[k], whole[k]) for k in whole)
    assert [s for s, _ in model.info["val_loss"]] == [4, 8]


def test_a_snapshot_is_the_saved_states_ema_weights_and_leaves_the_run_to_go_on(tmp_path, monkeypatch):
    monkeypatch.setattr(training, "SAVE_EVERY", 2)
    whole = weights(run())
    resume = state_path(tmp_path / "m.pt")
    config = TrainConfig(steps=STEPS, batch=8, warmup=2, val_every=4, val_batch=16, threads=1)
    with pytest.raises(UserError, match="no saved state"):
        training.snapshot(episodes(0), episodes(1, 3), "medium", net_config=NET, train_config=config, resume=resume)
    with pytest.raises(KeyboardInterrupt):
        run(resume, stop_at=5)
    saved = resume.read_bytes()
    half = training.snapshot(episodes(0), episodes(1, 3), "medium", net_config=NET, train_config=config,
                             resume=resume)
    ema = training.load_state(resume, training.run_key("medium", NET, config, episodes(0), None))[0]["ema"]
    got = weights(half)
    assert got.keys() == ema.keys() and all(torch.equal(got[k], ema[k]) for k in ema)
    assert not all(torch.equal(got[k], whole[k]) for k in whole)
    assert half.info["train_steps"] == 5 and half.info["snapshot_of"] == STEPS
    assert [s for s, _ in half.info["val_loss"]] == [4, 5] and resume.read_bytes() == saved
    done = weights(run(resume))                    # the run goes on from the state the snapshot read
    assert all(torch.equal(done[k], whole[k]) for k in whole)


def test_a_state_of_another_run_or_a_damaged_one_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(training, "SAVE_EVERY", 2)
    resume = state_path(tmp_path / "m.pt")
    with pytest.raises(KeyboardInterrupt):
        run(resume, stop_at=3)
    other = TrainConfig(steps=STEPS, batch=8, warmup=2, val_every=4, val_batch=16, threads=1, lr=1e-3)
    with pytest.raises(UserError, match="another training"):
        run(resume, config=other)
    resume.write_bytes(b"junk")
    with pytest.raises(UserError, match="damaged"):
        run(resume)


def test_the_position_loss_charges_a_repeated_bias_and_not_errors_that_cancel():
    x0 = torch.zeros(4, 5, 2 * 2)                     # 4 plans, 5 tokens of 2 frames of (x, y): T = 10
    assert training.position_loss(x0, x0, 2) == 0
    bias = x0 + 0.1                                    # every increment 0.1 off: the plan drifts 1.0
    flip = x0 + 0.1 * torch.tensor([1.0, 1.0, -1.0, -1.0])             # off by +-0.1, cancelling
    increments = ((bias - x0) ** 2).mean()
    assert ((flip - x0) ** 2).mean() == pytest.approx(float(increments))
    assert float(training.position_loss(bias, x0, 2)) == pytest.approx(0.01 * (11 * 21 / 6) / 10, rel=1e-5)
    assert training.position_loss(bias, x0, 2) > 3 * increments
    assert training.position_loss(flip, x0, 2) < increments


def test_a_run_with_the_position_loss_is_another_run_and_off_keeps_the_old_key(tmp_path, monkeypatch):
    monkeypatch.setattr(training, "SAVE_EVERY", 2)
    resume = state_path(tmp_path / "m.pt")
    with pytest.raises(KeyboardInterrupt):
        run(resume, stop_at=3)
    weighted = TrainConfig(steps=STEPS, batch=8, warmup=2, val_every=4, val_batch=16, threads=1, position_weight=1.0)
    with pytest.raises(UserError, match="another training"):
        run(resume, config=weighted)
    explicit_off = TrainConfig(steps=STEPS, batch=8, warmup=2, val_every=4, val_batch=16, threads=1, position_weight=0.0)
    assert run(resume, config=explicit_off).info["train_steps"] == STEPS
    trained = run(config=weighted)
    assert np.isfinite(trained.info["final_val_loss"])


def test_a_training_from_a_model_keeps_that_models_map_grid(monkeypatch):
    """`--init` from a model trained over another grid rectangle (the shipped large and giant models, from
    before the grid was fitted to the data) goes on over that model's grid; another depth is refused and
    the reason names the field."""
    first = run()
    wider = replace(NET, extent=(-1.0, -1.0, 5.0, 5.0))
    assert training.init_mismatch(first.config, wider) is None
    config = TrainConfig(steps=2, batch=8, warmup=1, val_every=2, val_batch=16, threads=1)
    more = train(episodes(0), episodes(1, 3), "medium", net_config=wider, train_config=config, init=first)
    assert more.config.extent == NET.extent == first.config.extent
    assert not all(torch.equal(a, b) for a, b in zip(weights(more).values(), weights(first).values()))
    reason = training.init_mismatch(first.config, replace(wider, layers=2))
    assert reason is not None and "layers 1 against 2" in reason and "extent" not in reason
