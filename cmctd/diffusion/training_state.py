"""A planner training's state on disk, so that a long training is a resumable command.

`train` saves the network, its EMA copy, the optimiser, the step, both random generators and the
validation history every `SAVE_EVERY` steps (and when it is interrupted) to a file beside the
checkpoint it trains; the same command run again goes on from there and ends with the weights an
uninterrupted run gives. The file is plain tensors and JSON strings (`checkpoint_file`: written
atomically, read with `weights_only=True`) and records a key of what the run trains (world, data,
network, schedule, initial weights): a state of another run is refused, never mixed in.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np

from cmctd.diffusion.checkpoint_file import read_payload, write_payload
from cmctd.errors import UserError

FORMAT = "cmctd-training-state"
SAVE_EVERY = 500


def state_path(checkpoint: Path) -> Path:
    """Where the training of `checkpoint` keeps its state until it is done."""
    checkpoint = Path(checkpoint)
    return checkpoint.with_name(checkpoint.name + ".resume")


def run_key(maze: str, net_config, train_config, episodes: np.ndarray, init_hash: str | None) -> str:
    """What a training run is, as a short hash: its world, network, schedule (torch threads and the
    validation interval aside: they change no weight), initial weights and training data."""
    schedule = {k: v for k, v in dataclasses.asdict(train_config).items() if k not in ("threads", "val_every")}
    if not schedule.get("position_weight"):           # off: the key of every run before the option existed
        schedule.pop("position_weight", None)
    h = hashlib.sha256(json.dumps({"maze": maze, "net": dataclasses.asdict(net_config), "train": schedule,
                                   "init": init_hash}, sort_keys=True, default=str).encode())
    h.update(np.ascontiguousarray(episodes, dtype=np.float32).tobytes())
    return h.hexdigest()[:16]


def save_state(path: Path, key: str, state: dict, val_history: list, seconds: float) -> None:
    """Write a trainer's `state` (tensors, and JSON-able values) with the run's key, atomically."""
    write_payload(path, {"format": FORMAT, "key": key, "state": state,
                         "meta": json.dumps({"val_history": val_history, "seconds": seconds})})


def load_state(path: Path, key: str) -> tuple[dict, list, float]:
    """The saved (state, validation history, seconds trained) of run `key` in `path`; a damaged file, or
    one of another run, is one `UserError` saying what to do."""
    payload = read_payload(path, "")
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise UserError(f"{path} is not a cmctd training state; delete it, or train with --restart")
    if payload.get("key") != key:
        raise UserError(f"{path} holds the state of another training (other data, network or settings); "
                        f"train with --restart to begin again, or run the command that made it")
    try:
        meta = json.loads(payload["meta"])
        return payload["state"], [list(v) for v in meta["val_history"]], float(meta["seconds"])
    except (KeyError, TypeError, ValueError, json.JSONDecodeError):
        raise UserError(f"{path} is damaged; delete it, or train with --restart") from None
