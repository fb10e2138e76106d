"""The vision checkpoint (VAE, position estimator, inverse dynamics): round trip, validation errors, and
`train-vision --init` (heads retrained) and `--inverse-only` (the planned states kept)."""

import numpy as np
import pytest
import torch

from tests.tiny_visual import NAME

from cmctd.planning import dataset_file
from cmctd.cluster.cli import main
from cmctd.errors import UserError
from cmctd.visual.vision import load_vision


def test_vision_checkpoint_round_trips_and_reports_validation_errors(tiny):
    world, files = tiny
    v = load_vision(files["vision"], NAME)
    frames = dataset_file.load_dataset(files["data"], NAME, extra=())["observations"][:5]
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


def test_train_vision_init_keeps_the_vae_and_retrains_the_heads(tiny, tmp_path):
    world, files = tiny
    out = tmp_path / "heads.pt"
    assert main(["train-vision", "--env", NAME, "--dataset", str(files["data"]), "--init", str(files["vision"]),
                 "--head-steps", "2", "--reach", "2", "--threads", "1", "--out", str(out)]) == 0
    old, new = load_vision(files["vision"], NAME), load_vision(out, NAME)
    assert all(torch.equal(a, b) for a, b in zip(old.vae.state_dict().values(), new.vae.state_dict().values()))
    assert new.reach == 2 and new.info["vae_from"] == old.content_hash
    assert not torch.equal(old.inverse[0].weight, new.inverse[0].weight)


def test_inverse_only_keeps_the_planned_states_so_the_planner_and_waypoints_serve_it(tiny, tmp_path):
    """`train-vision --init V --inverse-only --reach 1` (the paper's one-step controller) keeps V's VAE
    and estimator: same planned states (`states_key`), so V's planner, knowledge and waypoints load with
    it; a full head retrain (`--init` alone) gives other states, and V's planner refuses it."""
    from cmctd.visual.files import load_visual_setup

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
