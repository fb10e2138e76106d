"""The low-level controller learned from a world's dataset (cube arm, ant): a goal-conditioned policy
that drives the agent toward a planned state up to `horizon` (10) env steps ahead, in a given number of
steps.

Trained by behaviour cloning with hindsight goals: every (observation o_t, action a_t) of the dataset
is labelled with the planned state the data actually reached k steps later, s(o_{t+k})
(`world.plan_states`: the cube arm's effector, gripper and cubes; the ant's xy), k drawn from 1..horizon
afresh every `ControllerTraining.redraw` steps, so the policy learns a = pi(f(o_t), s_goal - s(o_t), k)
with f the world's `controller_obs` (the ant's without its xy). The steps to go matter: conditioned on
the offset alone (version 1), the cube policy took every offset for a 10-step move and undershot a
fixed subgoal as its time ran out (4 cm short after 10 steps). The paper uses a value-based policy
(Diffusion-QL) with the same subgoal interval; this is the simpler learned controller its issues allow,
judged in MuJoCo on held-out episodes by each family (`cmctd.cube.controller`, `cmctd.antmaze.controller`).

A world a controller serves has `name`, `state_dim`, `action_dim`, `plan_states(obs)`,
`controller_obs(obs, arm_frame)` and `controller_obs_dim(arm_frame)`.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from torch import nn

from cmctd.diffusion.checkpoint_file import content_hash, read_payload, write_payload
from cmctd.errors import UserError

#: The format a controller file is written in; the first cube controllers were written as the second.
FORMAT = "cmctd-controller"
FORMATS = (FORMAT, "cmctd-cube-controller")
VERSION = 2


@dataclass(frozen=True)
class ControllerConfig:
    obs_dim: int
    state_dim: int
    horizon: int = 10
    hidden: int = 256
    layers: int = 3
    #: cube worlds: observations in the arm's frame (`CubeWorld.arm_frame_obs`: no joint angles, cubes
    #: relative to the effector), so that heights the data never showed (a stack) look like ones it did
    arm_frame: bool = False
    action_dim: int = 5

    def to_dict(self) -> dict:
        return asdict(self)


class GoalPolicy(nn.Module):
    """MLP: (normalised observation, normalised goal offset, steps to go / horizon) -> action in [-1, 1]."""

    def __init__(self, config: ControllerConfig):
        super().__init__()
        sizes = [config.obs_dim + config.state_dim + 1] + [config.hidden] * config.layers
        layers: list[nn.Module] = []
        for a, b in zip(sizes[:-1], sizes[1:]):
            layers += [nn.Linear(a, b), nn.GELU()]
        self.body = nn.Sequential(*layers, nn.Linear(sizes[-1], config.action_dim))

    def forward(self, obs: torch.Tensor, offset: torch.Tensor, togo: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.body(torch.cat([obs, offset, togo], dim=-1)))


@dataclass
class GoalController:
    """The trained policy with its normalisation; `act` is what execution calls."""

    world: Any
    config: ControllerConfig
    net: GoalPolicy
    norm: dict[str, np.ndarray]
    info: dict = field(default_factory=dict)
    content_hash: str = ""

    def inputs(self, obs: np.ndarray, goal_states: np.ndarray, steps) -> tuple[torch.Tensor, ...]:
        obs = np.asarray(obs, dtype=np.float64)
        offset = np.asarray(goal_states, dtype=np.float64) - self.world.plan_states(obs)
        obs = self.world.controller_obs(obs, self.config.arm_frame)
        o = (obs - self.norm["obs_mean"]) / self.norm["obs_std"]
        d = offset / self.norm["offset_std"]
        k = np.broadcast_to(np.asarray(steps, dtype=np.float64), obs.shape[:-1])[..., None] / self.config.horizon
        return tuple(torch.as_tensor(x, dtype=torch.float32) for x in (o, d, k))

    @torch.no_grad()
    def act(self, obs: np.ndarray, goal_states: np.ndarray, steps=None) -> np.ndarray:
        """Actions [..., action_dim] that drive observations [..., obs_dim] toward planned states [..., state_dim]
        in `steps` env steps (1..horizon; default horizon)."""
        steps = self.config.horizon if steps is None else np.clip(steps, 1, self.config.horizon)
        return self.net(*self.inputs(obs, goal_states, steps)).double().numpy()


def hindsight_examples(world: Any, episodes: np.ndarray, actions: np.ndarray, horizon: int,
                       rng: np.random.Generator, states: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """From episodes [E, L, obs_dim] and their actions [E, L, action_dim]: every (o_t, s(o_{t+k}), a_t, k) with
    t + horizon inside the episode, k drawn from 1..horizon for each, flattened (`states`: the
    episodes' planned states, if already at hand)."""
    states = world.plan_states(episodes) if states is None else states
    e, length = episodes.shape[:2]
    steps = rng.integers(1, horizon + 1, size=(e, length - horizon))
    goals = np.take_along_axis(states, (np.arange(length - horizon)[None] + steps)[..., None], axis=1)
    obs = episodes[:, :-horizon].reshape(-1, episodes.shape[-1])
    acts = actions[:, :-horizon].reshape(-1, actions.shape[-1])
    return obs, goals.reshape(-1, states.shape[-1]), acts, steps.reshape(-1)


@dataclass(frozen=True)
class ControllerTraining:
    steps: int = 20000
    batch: int = 1024
    lr: float = 1e-3
    weight_decay: float = 1e-5
    seed: int = 0
    threads: int = 2
    redraw: int = 1000          # steps between fresh draws of the hindsight goals' steps to go


def train_controller(world: Any, episodes: np.ndarray, actions: np.ndarray, val_episodes: np.ndarray,
                     val_actions: np.ndarray, config: ControllerConfig | None = None,
                     training: ControllerTraining = ControllerTraining(), arm_frame: bool = False,
                     on_step: Callable[[int, float, float | None], None] | None = None) -> GoalController:
    """Behaviour cloning on hindsight goals; validation loss (action MSE) on the held-out episodes (their
    steps to go drawn once, seed-fixed)."""
    t0 = time.perf_counter()
    torch.set_num_threads(training.threads)
    torch.manual_seed(training.seed)
    config = config or ControllerConfig(world.controller_obs_dim(arm_frame), world.state_dim, arm_frame=arm_frame,
                                        action_dim=world.action_dim)
    rng = np.random.default_rng(training.seed)
    states = world.plan_states(episodes)
    obs, goals, acts, steps = hindsight_examples(world, episodes, actions, config.horizon, rng, states)
    offsets = goals - world.plan_states(obs)
    seen = world.controller_obs(obs, config.arm_frame)
    norm = {"obs_mean": seen.mean(0), "obs_std": seen.std(0) + 1e-6, "offset_std": offsets.std(0) + 1e-6}
    controller = GoalController(world, config, GoalPolicy(config), norm)
    x = controller.inputs(obs, goals, steps)
    a = torch.as_tensor(acts, dtype=torch.float32)
    v_obs, v_goals, v_acts, v_steps = hindsight_examples(world, val_episodes, val_actions, config.horizon,
                                                         np.random.default_rng(training.seed + 1))
    vx = controller.inputs(v_obs, v_goals, v_steps)
    va = torch.as_tensor(v_acts, dtype=torch.float32)
    opt = torch.optim.AdamW(controller.net.parameters(), lr=training.lr, weight_decay=training.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, training.steps)
    gen = torch.Generator().manual_seed(training.seed)
    history = []
    val_every = max(1, training.steps // 10)
    for step in range(1, training.steps + 1):
        if step % training.redraw == 0:
            _, goals, _, steps = hindsight_examples(world, episodes, actions, config.horizon, rng, states)
            x = controller.inputs(obs, goals, steps)
        idx = torch.randint(len(a), (training.batch,), generator=gen)
        controller.net.train()
        loss = ((controller.net(*(t[idx] for t in x)) - a[idx]) ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        val = None
        if step % val_every == 0 or step == training.steps:
            controller.net.eval()
            with torch.no_grad():
                val = float(((controller.net(*vx) - va) ** 2).mean())
            history.append([step, val])
        if on_step:
            on_step(step, loss.item(), val)
    controller.net.eval()
    controller.info = {"train_steps": training.steps, "batch": training.batch, "seed": training.seed,
                       "episodes": int(len(episodes)), "examples": int(len(a)), "val_loss": history,
                       "final_val_loss": history[-1][1], "train_seconds": round(time.perf_counter() - t0, 1)}
    return controller


def _payload(c: GoalController) -> dict:
    return {"format": FORMAT, "version": VERSION, "world": c.world.name,
            "config": json.dumps(c.config.to_dict(), sort_keys=True), "info": json.dumps(c.info, sort_keys=True),
            "norm": {k: torch.as_tensor(v, dtype=torch.float64) for k, v in c.norm.items()},
            "state": {k: v.detach().clone().contiguous() for k, v in c.net.state_dict().items()}}


def _hash(p: dict) -> str:
    return content_hash(f"{p['format']}|{p['version']}|{p['world']}|{p['config']}", (p["norm"], p["state"]))


def save_controller(c: GoalController, path: Path) -> str:
    payload = _payload(c)
    c.content_hash = payload["hash"] = _hash(payload)
    write_payload(path, payload)
    return c.content_hash


def load_controller(path: Path, world: Any) -> GoalController:
    """Read a controller checkpoint for `world` (or for one of the worlds of a tuple: the one it was trained
    on); a missing, damaged or foreign file is one `UserError`."""
    worlds = tuple(world) if isinstance(world, (tuple, list)) else (world,)
    payload = read_payload(path, f"train one with `cmctd-cluster train-controller --env {worlds[0].name}`")
    try:
        if payload.get("format") not in FORMATS:
            raise UserError(f"checkpoint {path} is not a controller")
        if payload["version"] != VERSION:
            raise UserError(f"controller {path} has version {payload['version']}, this cmctd reads {VERSION}")
        config = ControllerConfig(**json.loads(payload["config"]))
        net = GoalPolicy(config)
        net.load_state_dict(payload["state"])
        norm = {k: v.numpy() for k, v in payload["norm"].items()}
        recorded = payload["hash"]
    except UserError:
        raise
    except Exception as e:
        raise UserError(f"cannot read controller {path} ({type(e).__name__}); it is damaged") from None
    if _hash(payload) != recorded:
        raise UserError(f"controller {path} fails its content hash; it is damaged")
    world = next((w for w in worlds if w.name == payload["world"]), None)
    if world is None:
        raise UserError(f"controller {path} was trained on {payload['world']!r}, not "
                        f"{' or '.join(repr(w.name) for w in worlds)}")
    net.eval()
    return GoalController(world, config, net, norm, json.loads(payload["info"]), recorded)


def subgoal(taken: int, plan_states: int, horizon: int) -> tuple[int, int]:
    """The tracking rule: at env step `taken` of a plan of `plan_states` states, the planned state the
    controller drives toward (`horizon` ahead; the last one near the end) and the steps it has to get
    there (at least 1)."""
    ahead = min(taken + horizon, plan_states - 1)
    return ahead, max(1, ahead - taken)


