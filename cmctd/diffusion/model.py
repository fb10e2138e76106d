"""A trained planner model: network + normalisation + world id, and its checkpoint file
(`cmctd.diffusion.checkpoint_file`: tensors and JSON only, read with `weights_only`, content-hashed over the
config and every tensor).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from cmctd.diffusion.checkpoint_file import content_hash, read_payload, write_payload
from cmctd.errors import UserError
from cmctd.diffusion.network import Denoiser, NetConfig
from cmctd.artifacts import SHIPPED_CHECKPOINTS

FORMAT_VERSION = 1


@dataclass
class Normalizer:
    """How trajectories are encoded: tokens hold per-step increments x_i - x_{i-1}, z-scored by
    `step_std`, so the speed limit is a bound on token values and a plan's start is implicit; absolute
    starts are z-scored by `start_mean` / `start_std` for the network's conditioning input."""

    start_mean: np.ndarray
    start_std: np.ndarray
    step_std: np.ndarray

    _KEYS = ("start_mean", "start_std", "step_std")

    def to_tensors(self) -> dict[str, torch.Tensor]:
        return {k: torch.as_tensor(np.asarray(getattr(self, k), dtype=np.float32)) for k in self._KEYS}

    @classmethod
    def from_tensors(cls, t: dict[str, torch.Tensor]) -> "Normalizer":
        return cls(*(t[k].numpy().astype(np.float64) for k in cls._KEYS))

    def _std(self) -> torch.Tensor:
        return torch.as_tensor(np.asarray(self.step_std), dtype=torch.float32)

    def increment_bound(self, limits: torch.Tensor) -> torch.Tensor:
        """Per-axis world step bounds [B] -> the bounds on normalised increments [B, 1, D]."""
        return limits.view(-1, 1, 1) / self._std().view(1, 1, -1)

    def encode(self, frames: torch.Tensor) -> torch.Tensor:
        """World frames [B, 1 + T, D] (the frame before the first included) -> normalised increments [B, T, D]."""
        return (frames[:, 1:] - frames[:, :-1]) / self._std()

    def plan_frames(self, increments: torch.Tensor, starts: torch.Tensor) -> torch.Tensor:
        """Normalised increments [B, T, D] -> the world frames [B, T, D] after `starts` [B, D]."""
        return starts.unsqueeze(1) + torch.cumsum(increments * self._std(), dim=1)

    def net_inputs(self, x: torch.Tensor, starts: torch.Tensor, frame_stack: int) -> tuple[torch.Tensor, torch.Tensor]:
        """For tokens x [B, N, Dk] (history token first) and world starts [B, D]: the normalised start
        and the world frames [B, N, k, D] the tokens stand for, as the network takes them."""
        b, n, _ = x.shape
        dim = starts.shape[-1]
        inc = x.reshape(b, n, frame_stack, dim)
        plan = self.plan_frames(inc[:, 1:].reshape(b, -1, dim), starts)
        hist_steps = inc[:, 0] * self._std()                          # increments ending at s0
        after = hist_steps.sum(1, keepdim=True) - torch.cumsum(hist_steps, dim=1)
        hist = starts.unsqueeze(1) - after                           # frames s_{-k+1} .. s_0
        world = torch.cat([hist, plan], dim=1).reshape(b, n, frame_stack, dim)
        mean, std = (torch.as_tensor(np.asarray(v), dtype=torch.float32) for v in (self.start_mean, self.start_std))
        return (starts - mean) / std, world


@dataclass
class PlannerModel:
    """Everything sampling needs; `info` holds training facts (steps, time, losses, command)."""

    net: Denoiser
    norm: Normalizer
    maze: str
    info: dict = field(default_factory=dict)
    content_hash: str = ""

    @property
    def config(self) -> NetConfig:
        return self.net.config

    @property
    def horizon(self) -> int:
        return self.config.horizon

    def payload(self) -> dict:
        ema_state = {k: v.detach().clone().contiguous() for k, v in self.net.state_dict().items()}
        return {"format_version": FORMAT_VERSION, "maze": self.maze,
                "config": json.dumps(self.config.to_dict(), sort_keys=True),
                "info": json.dumps(self.info, sort_keys=True),
                "norm": self.norm.to_tensors(), "state": ema_state}


def _hash(payload: dict) -> str:
    return content_hash(f"{payload['format_version']}|{payload['maze']}|{payload['config']}",
                        (payload["norm"], payload["state"]))


def save_checkpoint(model: PlannerModel, path: Path) -> str:
    """Write `model` to `path` (atomically); returns and records its content hash."""
    payload = model.payload()
    model.content_hash = payload["hash"] = _hash(payload)
    write_payload(path, payload)
    return model.content_hash


def load_checkpoint(path: Path, maze: str | None = None) -> PlannerModel:
    """Read a checkpoint; a missing, corrupt or other-maze file raises `UserError` with what to do."""
    path = Path(path)
    payload = read_payload(path, f"train one with `cmctd-cluster train --maze {maze or 'MAZE'}`")
    try:
        if payload.get("format_version") != FORMAT_VERSION:
            raise UserError(f"checkpoint {path} has format {payload.get('format_version')!r}, "
                            f"this cmctd reads {FORMAT_VERSION}")
        raw = json.loads(payload["config"])
        config = NetConfig.from_dict(raw)
        recorded = payload["hash"]
        net = Denoiser(config)
        net.load_state_dict(payload["state"])
    except UserError:
        raise
    except Exception as e:  # any damage: truncated zip, wrong keys, wrong shapes
        raise UserError(f"cannot read checkpoint {path} ({type(e).__name__}); it is damaged or not a "
                        f"cmctd checkpoint") from None
    if _hash(payload) != recorded:
        raise UserError(f"checkpoint {path} fails its content hash; it is damaged")
    if maze is not None and payload["maze"] != maze:
        raise UserError(f"checkpoint {path} was trained on maze {payload['maze']!r}, not {maze!r}")
    net.eval()
    return PlannerModel(net, Normalizer.from_tensors(payload["norm"]), payload["maze"],
                        json.loads(payload["info"]), recorded)


def shipped_checkpoint(maze: str) -> Path:
    """The checkpoint committed with the package for `maze`."""
    return SHIPPED_CHECKPOINTS / f"{maze}.pt"


def load_model(maze: str, checkpoint: Path | None = None) -> PlannerModel:
    """The model of `maze`: `checkpoint` if given, else the one shipped with the package."""
    return load_checkpoint(checkpoint if checkpoint is not None else shipped_checkpoint(maze), maze)
