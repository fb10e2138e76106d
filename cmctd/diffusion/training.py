"""Training the planner model on a stitch dataset (Diffusion Forcing style, x0 objective).

Samples are windows of the 201-frame episodes: the history token (the `frame_stack` steps ending at a
state s0) and the `horizon` steps after it, encoded as increments (`Normalizer`). Noise levels: the plan tokens share one
level half of the time and draw one each otherwise (Diffusion Forcing); the history is clean 40 % of the
time (stitching), fully noised 30 % (a root plan with no past) and at a random level 30 %. Windows whose
s0 lies in the first frames have no full history and always get the noised one. A fraction
`TrainConfig.first_frame` of the windows starts at an episode's first state (a reset): where every cube
evaluation task starts, and otherwise one window in ~800 of a 1001-step episode. A goal-conditioned network
(`NetConfig.goal_dims`) is given those numbers of the window's last frame. The loss is the MSE of
the predicted clean plan tokens. AdamW with warm-up and cosine decay; the saved weights are an EMA.
A run saves its state as it goes (`training_state`) and the same run started again goes on from it.
"""

from __future__ import annotations

import copy
import json
import time
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from cmctd.diffusion.model import Normalizer, PlannerModel
from cmctd.diffusion.network import Denoiser, NetConfig
from cmctd.diffusion.schedule import NUM_LEVELS, add_noise, alpha_bars
from cmctd.diffusion.training_state import SAVE_EVERY, load_state, run_key, save_state
from cmctd.errors import UserError


@dataclass(frozen=True)
class TrainConfig:
    steps: int = 10000
    batch: int = 256
    lr: float = 5e-4
    weight_decay: float = 1e-4
    warmup: int = 500
    ema: float = 0.999
    val_every: int = 1000
    val_batch: int = 2048
    seed: int = 0
    threads: int = 2
    #: fraction of training windows whose s0 is an episode's first state
    first_frame: float = 0.0
    #: weight of the position loss beside the increments' (`position_loss`; 0: off, the shipped models)
    position_weight: float = 0.0


class WindowSampler:
    """Random training windows from episodes [E, L, D]: world frames s_{-k} .. s_h around a state s0
    (index k), whether the history is real (s0 at least k frames into its episode), and s0."""

    def __init__(self, episodes: np.ndarray, config: NetConfig, first_frame: float = 0.0):
        self.episodes = episodes.astype(np.float64)
        self.first_frame = first_frame
        self.k = config.frame_stack
        self.h = config.horizon
        if self.episodes.shape[1] < self.h + 1:
            raise ValueError(f"episodes of {self.episodes.shape[1]} frames are shorter than a plan "
                             f"({self.h + 1} frames)")

    def draw(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        e = rng.integers(len(self.episodes), size=n)
        t0 = rng.integers(0, self.episodes.shape[1] - self.h, size=n)          # index of s0
        if self.first_frame:
            t0 = np.where(rng.random(n) < self.first_frame, 0, t0)
        idx = np.clip(t0[:, None] + np.arange(-self.k, self.h + 1)[None], 0, None)
        frames = self.episodes[e[:, None], idx]                                 # [n, 1 + k + h, D]
        return frames, t0 >= self.k, frames[:, self.k]


def fit_normalizer(episodes: np.ndarray) -> Normalizer:
    """Start statistics over all positions, increment statistics over all steps."""
    dim = episodes.shape[-1]
    flat = episodes.reshape(-1, dim)
    steps = np.diff(episodes, axis=1).reshape(-1, dim)
    return Normalizer(flat.mean(0), flat.std(0), steps.std(0))


def _levels(rng: torch.Generator, n: int, config: NetConfig, full_history: torch.Tensor) -> torch.Tensor:
    p = config.plan_tokens
    shared = torch.randint(0, NUM_LEVELS, (n, 1), generator=rng).expand(n, p)
    independent = torch.randint(0, NUM_LEVELS, (n, p), generator=rng)
    use_shared = torch.rand(n, 1, generator=rng) < 0.5
    plan = torch.where(use_shared, shared, independent)
    u = torch.rand(n, generator=rng)
    hist = torch.where(u < 0.4, torch.zeros(n, dtype=torch.long),
                       torch.where(u < 0.7, torch.full((n,), NUM_LEVELS - 1),
                                   torch.randint(0, NUM_LEVELS, (n,), generator=rng)))
    hist = torch.where(full_history, hist, torch.full((n,), NUM_LEVELS - 1))
    return torch.cat([hist.unsqueeze(1), plan], dim=1)


def continued_config(init: NetConfig, net: NetConfig) -> NetConfig:
    """The network a training that goes on from a model of network `init` builds: `net` on `init`'s map
    grid. The grid features were learned over that rectangle; a model trained before the grid was fitted
    to the data (the shipped PointMaze large and giant models) has another one."""
    return replace(net, extent=init.extent)


def init_mismatch(init: NetConfig, net: NetConfig) -> str | None:
    """Why a model with network `init` cannot start a training of network `net` (None: it can: the same
    network, or `net` is `init` with offset features or a goal input added, on either map grid)."""
    net = continued_config(init, net)
    if init == net or net.extends(init):
        return None
    differ = ", ".join(f"{f.name} {getattr(init, f.name)} against {getattr(net, f.name)}"
                       for f in fields(NetConfig) if getattr(init, f.name) != getattr(net, f.name))
    return f"the initial model has another network than this run's ({differ})"


def position_loss(pred: torch.Tensor, x0: torch.Tensor, dim: int) -> torch.Tensor:
    """The squared error of the plan's positions (in units of one normalised step) that predicted
    increments `pred` and true ones `x0` (plan tokens [B, N, k * dim]) sum to, per frame, over the
    horizon: the increments' own loss charges a bias repeated over T steps T d^2 while the position it
    leaves at the plan's end is off by T d, so a plan may drift into a wall at little cost."""
    b = pred.shape[0]
    drift = torch.cumsum((pred - x0).reshape(b, -1, dim), dim=1)                     # [B, T, dim]
    return (drift ** 2).mean() / drift.shape[1]


class Trainer:
    """Holds the network, its EMA copy and the optimiser; `step()` is one gradient step."""

    def __init__(self, episodes: np.ndarray, val_episodes: np.ndarray, net_config: NetConfig,
                 train_config: TrainConfig, maze: str, init: PlannerModel | None = None):
        torch.set_num_threads(train_config.threads)
        torch.manual_seed(train_config.seed)
        self.cfg = train_config
        if init is not None:              # go on from a trained model, over its map grid
            reason = init_mismatch(init.config, net_config)
            if reason:
                raise ValueError(reason)
            net_config = continued_config(init.config, net_config)
        self.net_config = net_config
        self.maze = maze
        self.rng = np.random.default_rng(train_config.seed)
        self.trng = torch.Generator().manual_seed(train_config.seed)
        self.norm = fit_normalizer(episodes)
        self.sampler = WindowSampler(episodes, net_config, train_config.first_frame)
        self.net = Denoiser(net_config)
        if init is not None:              # its weights and the same data's normaliser
            if init.config == net_config:
                self.net.load_state_dict(init.net.state_dict())
            else:
                self.net.load_extended(init.net.state_dict(), init.config)
            self.norm = init.norm
        self.ema = copy.deepcopy(self.net).eval()
        self.opt = torch.optim.AdamW(self.net.parameters(), lr=train_config.lr,
                                     weight_decay=train_config.weight_decay)
        self.abar = alpha_bars()
        self.steps_done = 0
        vrng = np.random.default_rng(10_000 + train_config.seed)
        self.val_batch = self._batch(WindowSampler(val_episodes, net_config), vrng,
                                     torch.Generator().manual_seed(10_000 + train_config.seed),
                                     train_config.val_batch)

    def _batch(self, sampler: WindowSampler, rng: np.random.Generator, trng: torch.Generator, n: int):
        frames, full, s0 = sampler.draw(rng, n)
        x0 = self.norm.encode(torch.as_tensor(frames, dtype=torch.float32)).reshape(n, self.net_config.tokens, -1)
        levels = _levels(trng, n, self.net_config, torch.as_tensor(full))
        noise = torch.randn(x0.shape, generator=trng)
        x_t = add_noise(x0, noise, levels, self.abar)
        start, world = self.norm.net_inputs(x_t, torch.as_tensor(s0, dtype=torch.float32),
                                            self.net_config.frame_stack)
        goal = (torch.as_tensor(frames[:, -1, list(self.net_config.goal_dims)], dtype=torch.float32)
                if self.net_config.goal_dims else None)
        return x_t, levels, start, world, goal, x0

    def _loss(self, net: Denoiser, batch, position_weight: float = 0.0) -> torch.Tensor:
        x_t, levels, start, world, goal, x0 = batch
        pred = net(x_t, levels, start, world, goal)
        loss = ((pred[:, 1:] - x0[:, 1:]) ** 2).mean()
        if position_weight:
            loss = loss + position_weight * position_loss(pred[:, 1:], x0[:, 1:], self.net_config.state_dim)
        return loss

    def lr_at(self, step: int) -> float:
        if step < self.cfg.warmup:
            return self.cfg.lr * (step + 1) / self.cfg.warmup
        frac = (step - self.cfg.warmup) / max(1, self.cfg.steps - self.cfg.warmup)
        return float(self.cfg.lr * 0.5 * (1 + np.cos(np.pi * min(1.0, frac))))

    def step(self) -> float:
        for group in self.opt.param_groups:
            group["lr"] = self.lr_at(self.steps_done)
        self.net.train()
        loss = self._loss(self.net, self._batch(self.sampler, self.rng, self.trng, self.cfg.batch), self.cfg.position_weight)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.net.parameters(), 1.0)
        self.opt.step()
        with torch.no_grad():
            decay = min(self.cfg.ema, (1 + self.steps_done) / (10 + self.steps_done))
            for pe, p in zip(self.ema.parameters(), self.net.parameters()):
                pe.mul_(decay).add_(p.detach(), alpha=1 - decay)
        self.steps_done += 1
        return float(loss.detach())

    def state(self) -> dict:
        """Everything the next steps depend on (`training_state`): weights, optimiser, step, generators."""
        return {"net": self.net.state_dict(), "ema": self.ema.state_dict(), "opt": self.opt.state_dict(),
                "steps_done": self.steps_done, "rng": json.dumps(self.rng.bit_generator.state),
                "trng": self.trng.get_state(), "torch_rng": torch.get_rng_state()}

    def restore(self, state: dict) -> None:
        """Go on from a `state()` of the same run."""
        try:
            self.net.load_state_dict(state["net"])
            self.ema.load_state_dict(state["ema"])
            self.opt.load_state_dict(state["opt"])
            self.steps_done = int(state["steps_done"])
            self.rng.bit_generator.state = json.loads(state["rng"])
            self.trng.set_state(state["trng"])
            torch.set_rng_state(state["torch_rng"])
        except (KeyError, TypeError, ValueError, RuntimeError) as e:
            raise UserError(f"the saved training state does not fit this network ({type(e).__name__}); "
                            f"train with --restart") from None

    @torch.no_grad()
    def val_loss(self) -> float:
        return float(self._loss(self.ema, self.val_batch))

    def model(self, info: dict) -> PlannerModel:
        return PlannerModel(copy.deepcopy(self.ema).eval(), self.norm, self.maze, info)


def _resumed(episodes: np.ndarray, val_episodes: np.ndarray, maze: str, net_config: NetConfig,
             train_config: TrainConfig, init: PlannerModel | None,
             resume: Path | None) -> tuple[Trainer, str, list, float]:
    """A trainer, gone on to the state saved in `resume` if there is one, with the run's key and its
    validation history and seconds trained."""
    trainer = Trainer(episodes, val_episodes, net_config, train_config, maze, init)
    val_history, before = [], 0.0
    key = run_key(maze, trainer.net_config, train_config, episodes, init.content_hash if init is not None else None)
    if resume is not None and Path(resume).is_file():
        state, val_history, before = load_state(resume, key)
        trainer.restore(state)
    return trainer, key, val_history, before


def _info(trainer: Trainer, episodes: np.ndarray, val_history: list, seconds: float) -> dict:
    cfg = trainer.cfg
    return {"train_steps": trainer.steps_done, "batch": cfg.batch, "seed": cfg.seed,
            "train_seconds": round(seconds, 1), "val_loss": val_history,
            "final_val_loss": val_history[-1][1], "episodes": int(len(episodes))}


def train(episodes: np.ndarray, val_episodes: np.ndarray, maze: str, *, net_config: NetConfig = NetConfig(),
          train_config: TrainConfig = TrainConfig(), init: PlannerModel | None = None,
          on_step: Callable[[int, float, float | None], None] | None = None,
          resume: Path | None = None) -> PlannerModel:
    """Train and return the EMA model; `on_step(step, loss, val_loss_or_None)` reports progress. With
    `init`, training starts from that model's (EMA) weights with a fresh schedule. With `resume` (a
    `training_state` file), the run goes on from the state saved there, if any, and saves its own every
    `SAVE_EVERY` steps and when interrupted; the caller removes the file once the model is saved."""
    t0 = time.perf_counter()
    trainer, key, val_history, before = _resumed(episodes, val_episodes, maze, net_config, train_config, init,
                                                 resume)

    def save() -> None:
        save_state(resume, key, trainer.state(), val_history, before + time.perf_counter() - t0)

    try:
        for s in range(trainer.steps_done, train_config.steps):
            loss = trainer.step()
            val = None
            if (s + 1) % train_config.val_every == 0 or s + 1 == train_config.steps:
                val = trainer.val_loss()
                val_history.append([s + 1, val])
            if resume is not None and (s + 1) % SAVE_EVERY == 0 and s + 1 < train_config.steps:
                save()
            if on_step is not None:
                on_step(s + 1, loss, val)
    except KeyboardInterrupt:
        if resume is not None and trainer.steps_done:
            save()
        raise
    return trainer.model(_info(trainer, episodes, val_history, before + time.perf_counter() - t0))


def snapshot(episodes: np.ndarray, val_episodes: np.ndarray, maze: str, *, net_config: NetConfig = NetConfig(),
             train_config: TrainConfig = TrainConfig(), init: PlannerModel | None = None,
             resume: Path) -> PlannerModel:
    """The EMA model of the state that a running or interrupted training saved in `resume`, without
    training on: a long training judged half-way, with the weights the whole run has at that step (its
    validation loss measured now). The state stays, so the training goes on from it."""
    if not Path(resume).is_file():
        raise UserError(f"no saved state of this training in {resume}: run the same command without "
                        f"--snapshot (it saves every {SAVE_EVERY} steps and when stopped)")
    trainer, _, val_history, before = _resumed(episodes, val_episodes, maze, net_config, train_config, init, resume)
    if not val_history or val_history[-1][0] != trainer.steps_done:
        val_history = val_history + [[trainer.steps_done, trainer.val_loss()]]
    info = _info(trainer, episodes, val_history, before)
    info["snapshot_of"] = train_config.steps
    return trainer.model(info)
