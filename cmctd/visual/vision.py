"""What the visual worlds' planner perceives with, learned from the frames of its dataset: the VAE
(`cmctd.visual.vae`), a position estimator and an inverse dynamics model over its latents (paper, appendix C,
visual maze, after MCTD), kept together in one checkpoint (`cmctd-cluster train-vision`).

- The position estimator, an MLP z -> (x, y), is trained on the dataset's recorded positions (`qpos`,
  kept beside the frames for this): at planning time it reads the agent's approximate position from a
  frame, for goal guidance and the search's progress, never the simulator's.
- The inverse dynamics model, an MLP (z_{t-1}, z_t, z_{t+k}, k) -> a_t (three latents: a frame shows no
  velocity), is the low-level controller. The paper's is k = 1; here k runs 1..`reach` (hindsight, as
  the cube controller's subgoals): a step moves the agent 0.2, a third of a pixel, so the latent one
  step ahead often shows no motion at all, while one `reach` steps ahead does.
- The VAE may be trained with an auxiliary position loss (`VisionTraining.position_weight`: an MLP on
  the latent means predicts the recorded position), so that its 8 numbers hold where the agent is;
  the estimator is then trained afresh on the finished latents.
- A planned state is `plan_state`: the estimated position, then the latent ([x̂, ŷ, z_1..z_8]), so
  guidance and the plan's plausibility act on positions the planner itself estimates.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch import nn

from cmctd.diffusion.checkpoint_file import content_hash, read_payload, write_payload
from cmctd.errors import UserError
from cmctd.visual.vae import VAE, VAEConfig, foreground, to_tensor

FORMAT = "cmctd-vision"
VERSION = 1
ACTION_DIM = 2


def mlp(inputs: int, outputs: int, hidden: int = 256, layers: int = 3) -> nn.Sequential:
    sizes = [inputs] + [hidden] * layers
    mods: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        mods += [nn.Linear(a, b), nn.GELU()]
    return nn.Sequential(*mods, nn.Linear(sizes[-1], outputs))


@dataclass(frozen=True)
class VisionTraining:
    vae_steps: int = 2000
    vae_batch: int = 64
    vae_lr: float = 1e-3
    head_steps: int = 3000
    head_batch: int = 1024
    head_lr: float = 1e-3
    seed: int = 0
    threads: int = 2
    #: the inverse dynamics is trained for targets 1..reach steps ahead (1: the paper's)
    reach: int = 1
    #: weight of an auxiliary position loss on the VAE's latent means while the VAE trains (0: the paper's
    #: plain VAE, whose latents held the ~2-pixel agent's position only roughly)
    position_weight: float = 0.0


@dataclass
class VisionModel:
    """The VAE, the latent statistics (the heads read z-scored latents), the two heads, the median frame,
    and `info` (training facts and validation errors)."""

    vae: VAE
    z_mean: torch.Tensor
    z_std: torch.Tensor
    xy_mean: torch.Tensor
    xy_std: torch.Tensor
    estimator: nn.Module
    inverse: nn.Module
    background: torch.Tensor
    world: str
    info: dict = field(default_factory=dict)
    content_hash: str = ""
    reach: int = 1
    #: the vision checkpoint whose planned states these are, when only the inverse dynamics was retrained
    states_from: str = ""

    @property
    def states_key(self) -> str:
        """Which planned states this vision gives (`plan_state`): what planners, knowledge and waypoints
        made from its states record and are checked against."""
        return self.states_from or self.content_hash

    @property
    def latent(self) -> int:
        return self.vae.config.latent

    @property
    def state_dim(self) -> int:
        return 2 + self.latent

    @torch.no_grad()
    def encode(self, frames: np.ndarray, batch: int = 1024) -> np.ndarray:
        """Latent means [B, latent] of uint8 frames [B, 64, 64, 3]."""
        out = [self.vae.encode(to_tensor(frames[i:i + batch]))[0] for i in range(0, len(frames), batch)]
        return torch.cat(out).double().numpy() if out else np.zeros((0, self.latent))

    @torch.no_grad()
    def position(self, z: np.ndarray) -> np.ndarray:
        """Estimated (x, y) [..., 2] of latents [..., latent]."""
        z = torch.as_tensor(np.asarray(z), dtype=torch.float32)
        xy = self.estimator((z - self.z_mean) / self.z_std) * self.xy_std + self.xy_mean
        return xy.double().numpy()

    def plan_state(self, z: np.ndarray) -> np.ndarray:
        """Planned states [..., 2 + latent] of latents: estimated position, then the latent."""
        z = np.asarray(z, dtype=np.float64)
        return np.concatenate([self.position(z), z], axis=-1)

    def states(self, frames: np.ndarray) -> np.ndarray:
        """Planned states of uint8 frames [B, 64, 64, 3]."""
        return self.plan_state(self.encode(frames))

    @torch.no_grad()
    def action(self, before: np.ndarray, now: np.ndarray, after: np.ndarray, ahead=1) -> np.ndarray:
        """Actions [B, 2] in [-1, 1] taking latent `now` toward `after`, `ahead` (1..reach, one or [B])
        steps away; `before` is the latent a step earlier."""
        zs = [(torch.tensor(np.asarray(v), dtype=torch.float32).reshape(-1, self.latent) - self.z_mean) / self.z_std
              for v in (before, now, after)]
        k = torch.as_tensor(np.broadcast_to(np.asarray(ahead, dtype=np.float32), (len(zs[0]),)).copy()).view(-1, 1)
        return torch.tanh(self.inverse(torch.cat(zs + [k / self.reach], dim=-1))).double().numpy()

    @torch.no_grad()
    def decode(self, z: np.ndarray) -> np.ndarray:
        """uint8 frames [B, 64, 64, 3] of latents [B, latent]."""
        img = self.vae.decode(torch.as_tensor(np.asarray(z), dtype=torch.float32).reshape(-1, self.latent))
        return (img.permute(0, 2, 3, 1).clamp(0, 1) * 255).round().to(torch.uint8).numpy()


def median_frame(frames: np.ndarray, sample: int = 2000) -> torch.Tensor:
    """The per-pixel median of up to `sample` evenly spread frames: the static background, [3, H, W]."""
    pick = frames[:: max(1, len(frames) // sample)]
    return to_tensor(np.median(pick, axis=0).astype(np.uint8)[None])[0]


def _cosine_lr(opt, base: float, step: int, total: int) -> None:
    for g in opt.param_groups:
        g["lr"] = base * 0.5 * (1 + np.cos(np.pi * step / max(1, total)))


def triples(z: np.ndarray, actions: np.ndarray, length: int, ahead: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Inverse dynamics examples within episodes of `length` steps: ([z_{t-1}, z_t, z_{t+ahead}], a_t)."""
    e = len(z) // length
    z = z.reshape(e, length, -1)
    a = actions.reshape(e, length, -1)
    x = np.concatenate([z[:, :-1 - ahead], z[:, 1:length - ahead], z[:, 1 + ahead:]], axis=-1).reshape(-1, 3 * z.shape[-1])
    return x, a[:, 1:length - ahead].reshape(-1, a.shape[-1])


def inverse_examples(z: np.ndarray, actions: np.ndarray, length: int, reach: int) -> tuple[np.ndarray, np.ndarray]:
    """`triples` for every k in 1..reach, each with its k / reach as a last input."""
    xs, ys = [], []
    for k in range(1, reach + 1):
        x, y = triples(z, actions, length, k)
        xs.append(np.concatenate([x, np.full((len(x), 1), k / reach)], axis=-1))
        ys.append(y)
    return np.concatenate(xs).astype(np.float32), np.concatenate(ys).astype(np.float32)


def _fit_head(net: nn.Module, x: torch.Tensor, y: torch.Tensor, cfg: VisionTraining, rng: torch.Generator,
              squash: bool, on_step: Callable[[str, int, float], None] | None, name: str) -> None:
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.head_lr, weight_decay=1e-4)
    for s in range(cfg.head_steps):
        _cosine_lr(opt, cfg.head_lr, s, cfg.head_steps)
        idx = torch.randint(0, len(x), (cfg.head_batch,), generator=rng)
        pred = net(x[idx])
        loss = ((torch.tanh(pred) if squash else pred) - y[idx]).pow(2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if on_step:
            on_step(name, s + 1, float(loss.detach()))


def train_vision(world: str, train: dict[str, np.ndarray], val: dict[str, np.ndarray], length: int,
                 cfg: VisionTraining = VisionTraining(), vae_config: VAEConfig = VAEConfig(),
                 on_step: Callable[[str, int, float], None] | None = None, init: VisionModel | None = None,
                 inverse_only: bool = False) -> VisionModel:
    """Train the VAE on the frames, then the estimator and the inverse dynamics on their latents;
    `train` / `val` are dataset splits (observations, actions, qpos) of episodes of `length` steps.
    With `init`, its VAE is kept (not trained again) and only the heads are trained; with `inverse_only`
    also its estimator: the planned states are init's (`states_key`), so its planner, knowledge and
    waypoints serve the new controller too."""
    if inverse_only and init is None:
        raise ValueError("inverse_only retrains the controller of an `init` vision")
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = torch.Generator().manual_seed(cfg.seed)
    t0 = time.perf_counter()
    frames = train["observations"]
    background = median_frame(frames) if init is None else init.background
    vae = VAE(vae_config, background) if init is None else init.vae
    vae_config = vae.config
    xy = train["qpos"][:, :2].astype(np.float64)
    xy_mean, xy_std = torch.as_tensor(xy.mean(0), dtype=torch.float32), torch.as_tensor(xy.std(0), dtype=torch.float32)
    xy_n = (torch.as_tensor(xy, dtype=torch.float32) - xy_mean) / xy_std
    guide = mlp(vae_config.latent, 2)       # the auxiliary position head (`VisionTraining.position_weight`)
    opt = torch.optim.Adam(list(vae.parameters()) + list(guide.parameters()), lr=cfg.vae_lr)
    for s in range(cfg.vae_steps if init is None else 0):
        _cosine_lr(opt, cfg.vae_lr, s, cfg.vae_steps)
        idx = np.sort(torch.randint(0, len(frames), (cfg.vae_batch,), generator=rng).numpy())
        loss, mean = vae.loss(to_tensor(frames[idx]), background, rng)
        if cfg.position_weight:
            loss = loss + cfg.position_weight * (guide(mean) - xy_n[idx]).pow(2).sum(-1).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if on_step:
            on_step("vae", s + 1, float(loss.detach()) / (64 * 64 * 3))
    vae.eval()
    vae_seconds = time.perf_counter() - t0
    partial = VisionModel(vae, torch.zeros(vae_config.latent), torch.ones(vae_config.latent), torch.zeros(2),
                          torch.ones(2), nn.Identity(), nn.Identity(), background, world)
    z = partial.encode(frames)
    if inverse_only:             # the planned states stay init's: its latent statistics and estimator
        z_mean, z_std, xy_mean, xy_std, estimator = init.z_mean, init.z_std, init.xy_mean, init.xy_std, init.estimator
    else:
        z_mean = torch.as_tensor(z.mean(0), dtype=torch.float32)
        z_std = torch.as_tensor(z.std(0) + 1e-6, dtype=torch.float32)
    zn = (torch.as_tensor(z, dtype=torch.float32) - z_mean) / z_std
    if not inverse_only:
        estimator = mlp(vae_config.latent, 2)
        _fit_head(estimator, zn, (torch.as_tensor(xy, dtype=torch.float32) - xy_mean) / xy_std, cfg, rng, False,
                  on_step, "estimator")
    x3, a = inverse_examples(zn.numpy(), train["actions"], length, cfg.reach)
    inverse = mlp(3 * vae_config.latent + 1, ACTION_DIM)
    _fit_head(inverse, torch.as_tensor(x3), torch.as_tensor(a), cfg, rng, True, on_step, "inverse")
    model = VisionModel(vae, z_mean, z_std, xy_mean, xy_std, estimator.eval(), inverse.eval(), background, world,
                        reach=cfg.reach, states_from=init.states_key if inverse_only else "")
    info = {"train_seconds": round(time.perf_counter() - t0, 1),
            "vae_seconds": round(vae_seconds, 1) if init is None else init.info.get("vae_seconds"),
            "vae_from": init.content_hash if init is not None else None,
            "frames": int(len(frames)), "training": asdict(cfg), **validation_errors(model, val, length)}
    model.info = info
    return model


@torch.no_grad()
def validation_errors(model: VisionModel, val: dict[str, np.ndarray], length: int, sample: int = 5000) -> dict:
    """Errors on held-out frames: reconstruction (mean squared error per pixel value in [0, 1], over all
    pixels and over the foreground pixels), position estimate (world units), inverse dynamics (action)."""
    frames = val["observations"]
    pick = np.linspace(0, len(frames) - 1, min(sample, len(frames))).astype(int)
    x = to_tensor(frames[pick])
    zall = model.encode(frames)
    z = zall[pick]
    recon = model.vae.decode(torch.as_tensor(z, dtype=torch.float32))
    fg = foreground(x, model.background).expand_as(x).bool()
    err = (recon - x) ** 2
    xy_err = np.linalg.norm(model.position(z) - val["qpos"][pick, :2], axis=-1)
    out = {"val_recon_mse": float(err.mean()), "val_recon_mse_foreground": float(err[fg].mean()) if fg.any() else 0.0,
           "val_position_error_mean": float(xy_err.mean()), "val_position_error_median": float(np.median(xy_err)),
           "val_position_error_p90": float(np.percentile(xy_err, 90)), "val_frames": int(len(frames)),
           "reach": model.reach}
    for ahead in sorted({1, model.reach}):
        x3, a = triples(zall, val["actions"], length, ahead)
        third = x3.shape[1] // 3
        pred = model.action(x3[:, :third], x3[:, third:2 * third], x3[:, 2 * third:], ahead)
        a = a.astype(np.float64)
        out[f"val_action_mse_ahead{ahead}"] = float(((pred - a) ** 2).mean())
        out[f"val_action_r2_ahead{ahead}"] = float(1 - ((pred - a) ** 2).sum() / ((a - a.mean(0)) ** 2).sum())
    return out


def _tensors(m: VisionModel) -> dict[str, torch.Tensor]:
    t = {f"vae.{k}": v for k, v in m.vae.state_dict().items()}
    t.update({f"estimator.{k}": v for k, v in m.estimator.state_dict().items()})
    t.update({f"inverse.{k}": v for k, v in m.inverse.state_dict().items()})
    t.update(z_mean=m.z_mean, z_std=m.z_std, xy_mean=m.xy_mean, xy_std=m.xy_std, background=m.background)
    return {k: v.detach().clone().contiguous() for k, v in t.items()}


def _hash(p: dict) -> str:
    header = f"{p['format']}|{p['version']}|{p['world']}|{p['vae_config']}|{p['reach']}"
    if p.get("states_from"):
        header += f"|{p['states_from']}"
    return content_hash(header, [p["tensors"]])


def save_vision(m: VisionModel, path: Path) -> str:
    p = {"format": FORMAT, "version": VERSION, "world": m.world, "vae_config": json.dumps(m.vae.config.to_dict()),
         "reach": m.reach, **({"states_from": m.states_from} if m.states_from else {}),
         "info": json.dumps(m.info, sort_keys=True), "tensors": _tensors(m)}
    m.content_hash = p["hash"] = _hash(p)
    write_payload(path, p)
    return m.content_hash


def load_vision(path: Path, world: str) -> VisionModel:
    """Read a vision checkpoint; a missing, damaged or foreign file is one `UserError`."""
    p = read_payload(path, f"train one with `cmctd-cluster train-vision --env {world}`")
    if not isinstance(p, dict) or p.get("format") != FORMAT:
        raise UserError(f"checkpoint {path} is not a vision checkpoint (train one with "
                        f"`cmctd-cluster train-vision --env {world}`)")
    try:
        t = p["tensors"]
        vae = VAE(VAEConfig(**json.loads(p["vae_config"])))
        vae.load_state_dict({k[4:]: v for k, v in t.items() if k.startswith("vae.")})
        estimator = mlp(vae.config.latent, 2)
        estimator.load_state_dict({k[10:]: v for k, v in t.items() if k.startswith("estimator.")})
        inverse = mlp(3 * vae.config.latent + 1, ACTION_DIM)
        inverse.load_state_dict({k[8:]: v for k, v in t.items() if k.startswith("inverse.")})
        recorded = p["hash"]
    except Exception as e:
        raise UserError(f"cannot read vision checkpoint {path} ({type(e).__name__}); it is damaged") from None
    if _hash(p) != recorded:
        raise UserError(f"checkpoint {path} fails its content hash; it is damaged")
    if p["world"] != world:
        raise UserError(f"checkpoint {path} was trained on {p['world']!r}, not {world!r}")
    return VisionModel(vae.eval(), t["z_mean"], t["z_std"], t["xy_mean"], t["xy_std"], estimator.eval(),
                       inverse.eval(), t["background"], p["world"], json.loads(p["info"]), recorded, int(p["reach"]),
                       str(p.get("states_from", "")))
