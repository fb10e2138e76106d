"""The cube worlds' low-level controller, learned from the play data: a goal-conditioned policy that
drives the arm toward a planned state `horizon` (10) env steps ahead.

Trained by behaviour cloning with hindsight goals: every (observation o_t, action a_t) of the dataset
is labelled with the planned state the data actually reached `horizon` steps later, s(o_{t+horizon})
(`CubeWorld.plan_states`: effector, gripper, cubes), so the policy learns a = pi(o_t, s_goal - s(o_t)).
The paper uses a value-based policy (Diffusion-QL) with the same subgoal interval; this is the simpler
learned controller the issue allows, judged by `evaluate_controller` on held-out episodes in MuJoCo.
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

from cmctd.checkpoint_file import content_hash, read_payload, write_payload
from cmctd.cube import CubeWorld, quiet_reset
from cmctd.errors import UserError

FORMAT = "cmctd-cube-controller"
VERSION = 1
ACTION_DIM = 5


@dataclass(frozen=True)
class ControllerConfig:
    obs_dim: int
    state_dim: int
    horizon: int = 10
    hidden: int = 256
    layers: int = 3

    def to_dict(self) -> dict:
        return asdict(self)


class GoalPolicy(nn.Module):
    """MLP: (normalised observation, normalised goal offset) -> action in [-1, 1]."""

    def __init__(self, config: ControllerConfig):
        super().__init__()
        sizes = [config.obs_dim + config.state_dim] + [config.hidden] * config.layers
        layers: list[nn.Module] = []
        for a, b in zip(sizes[:-1], sizes[1:]):
            layers += [nn.Linear(a, b), nn.GELU()]
        self.body = nn.Sequential(*layers, nn.Linear(sizes[-1], ACTION_DIM))

    def forward(self, obs: torch.Tensor, offset: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.body(torch.cat([obs, offset], dim=-1)))


@dataclass
class CubeController:
    """The trained policy with its normalisation; `act` is what execution calls."""

    world: CubeWorld
    config: ControllerConfig
    net: GoalPolicy
    norm: dict[str, np.ndarray]
    info: dict = field(default_factory=dict)
    content_hash: str = ""

    def inputs(self, obs: np.ndarray, goal_states: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        obs = np.asarray(obs, dtype=np.float64)
        offset = np.asarray(goal_states, dtype=np.float64) - self.world.plan_states(obs)
        o = (obs - self.norm["obs_mean"]) / self.norm["obs_std"]
        d = offset / self.norm["offset_std"]
        return torch.as_tensor(o, dtype=torch.float32), torch.as_tensor(d, dtype=torch.float32)

    @torch.no_grad()
    def act(self, obs: np.ndarray, goal_states: np.ndarray) -> np.ndarray:
        """Actions [..., 5] that drive observations [..., obs_dim] toward planned states [..., state_dim]."""
        return self.net(*self.inputs(obs, goal_states)).double().numpy()


def hindsight_examples(world: CubeWorld, episodes: np.ndarray, actions: np.ndarray, horizon: int
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """From episodes [E, L, obs_dim] and their actions [E, L, 5]: every (o_t, s(o_{t+h}), a_t) with
    t + h inside the episode, flattened."""
    states = world.plan_states(episodes)
    obs = episodes[:, :-horizon].reshape(-1, episodes.shape[-1])
    goals = states[:, horizon:].reshape(-1, states.shape[-1])
    acts = actions[:, :-horizon].reshape(-1, actions.shape[-1])
    return obs, goals, acts


@dataclass(frozen=True)
class ControllerTraining:
    steps: int = 20000
    batch: int = 1024
    lr: float = 1e-3
    weight_decay: float = 1e-5
    seed: int = 0
    threads: int = 2


def train_controller(world: CubeWorld, episodes: np.ndarray, actions: np.ndarray, val_episodes: np.ndarray,
                     val_actions: np.ndarray, config: ControllerConfig | None = None,
                     training: ControllerTraining = ControllerTraining(),
                     on_step: Callable[[int, float, float | None], None] | None = None) -> CubeController:
    """Behaviour cloning on hindsight goals; validation loss (action MSE) on the held-out episodes."""
    t0 = time.perf_counter()
    torch.set_num_threads(training.threads)
    torch.manual_seed(training.seed)
    config = config or ControllerConfig(world.obs_dim, world.state_dim)
    obs, goals, acts = hindsight_examples(world, episodes, actions, config.horizon)
    offsets = goals - world.plan_states(obs)
    norm = {"obs_mean": obs.mean(0), "obs_std": obs.std(0) + 1e-6, "offset_std": offsets.std(0) + 1e-6}
    controller = CubeController(world, config, GoalPolicy(config), norm)
    o, d = controller.inputs(obs, goals)
    a = torch.as_tensor(acts, dtype=torch.float32)
    v_obs, v_goals, v_acts = hindsight_examples(world, val_episodes, val_actions, config.horizon)
    vo, vd = controller.inputs(v_obs, v_goals)
    va = torch.as_tensor(v_acts, dtype=torch.float32)
    opt = torch.optim.AdamW(controller.net.parameters(), lr=training.lr, weight_decay=training.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, training.steps)
    gen = torch.Generator().manual_seed(training.seed)
    history = []
    val_every = max(1, training.steps // 10)
    for step in range(1, training.steps + 1):
        idx = torch.randint(len(o), (training.batch,), generator=gen)
        controller.net.train()
        loss = ((controller.net(o[idx], d[idx]) - a[idx]) ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        val = None
        if step % val_every == 0 or step == training.steps:
            controller.net.eval()
            with torch.no_grad():
                val = float(((controller.net(vo, vd) - va) ** 2).mean())
            history.append([step, val])
        if on_step:
            on_step(step, float(loss), val)
    controller.net.eval()
    controller.info = {"train_steps": training.steps, "batch": training.batch, "seed": training.seed,
                       "episodes": int(len(episodes)), "examples": int(len(o)), "val_loss": history,
                       "final_val_loss": history[-1][1], "train_seconds": round(time.perf_counter() - t0, 1)}
    return controller


def _payload(c: CubeController) -> dict:
    return {"format": FORMAT, "version": VERSION, "world": c.world.name,
            "config": json.dumps(c.config.to_dict(), sort_keys=True), "info": json.dumps(c.info, sort_keys=True),
            "norm": {k: torch.as_tensor(v, dtype=torch.float64) for k, v in c.norm.items()},
            "state": {k: v.detach().clone().contiguous() for k, v in c.net.state_dict().items()}}


def _hash(p: dict) -> str:
    return content_hash(f"{p['format']}|{p['version']}|{p['world']}|{p['config']}", (p["norm"], p["state"]))


def save_controller(c: CubeController, path: Path) -> str:
    payload = _payload(c)
    c.content_hash = payload["hash"] = _hash(payload)
    write_payload(path, payload)
    return c.content_hash


def load_controller(path: Path, world: CubeWorld) -> CubeController:
    """Read a controller checkpoint for `world`; a missing, damaged or foreign file is one `UserError`."""
    payload = read_payload(path, f"train one with `cmctd-cluster train-controller --env {world.name}`")
    try:
        if payload.get("format") != FORMAT:
            raise UserError(f"checkpoint {path} is not a cube controller")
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
    if payload["world"] != world.name:
        raise UserError(f"controller {path} was trained on {payload['world']!r}, not {world.name!r}")
    net.eval()
    return CubeController(world, config, net, norm, json.loads(payload["info"]), recorded)


def evaluate_controller(controller: CubeController, data: dict[str, np.ndarray], starts: int = 200,
                        seed: int = 0, tolerance: float = 0.02,
                        policy: str = "learned") -> dict[str, float]:
    """From `starts` random states of held-out episodes (restored in MuJoCo from their qpos / qvel), run
    `horizon` steps toward the state the data reached `horizon` steps later, and measure how close the
    effector and the cubes get (success: both within `tolerance`; `moving_*`: the starts at which a
    cube moves more than `tolerance` in the window, the part a planner needs the controller for). policy: 'learned' (the controller), 'replay' (the data's own actions:
    what an exact tracker would do) or 'still' (zero actions: the floor)."""
    world = controller.world
    h = controller.config.horizon
    obs, qpos, qvel, acts = data["observations"], data["qpos"], data["qvel"], data["actions"]
    ends = np.flatnonzero(data["terminals"])
    starts_of = np.r_[0, ends[:-1] + 1]
    rng = np.random.default_rng(seed)
    env = world.make_env(terminate_at_goal=False, mode="data_collection", max_episode_steps=10_000)
    quiet_reset(env, seed=seed)
    u = env.unwrapped
    eff_err, cube_err, moves = [], [], []
    for _ in range(starts):
        e = rng.integers(len(ends))
        t = int(rng.integers(starts_of[e], ends[e] - h))
        u.set_state(qpos[t].astype(np.float64), qvel[t].astype(np.float64))
        ob = u.compute_observation()
        goal = world.plan_states(obs[t + h])
        start_state = world.plan_states(obs[t])
        moves.append(max(float(np.linalg.norm(goal[world.cube_dims(i)] - start_state[world.cube_dims(i)]))
                         for i in range(world.cubes)) > tolerance)
        for k in range(h):
            if policy == "learned":
                a = controller.act(ob[None], goal[None])[0]
            elif policy == "replay":
                a = acts[t + k]
            else:
                a = np.zeros(ACTION_DIM)
            ob, *_ = env.step(np.clip(a, -1, 1))
        now = world.plan_states(ob)
        eff_err.append(float(np.linalg.norm(now[:3] - goal[:3])))
        cube_err.append(max(float(np.linalg.norm(now[world.cube_dims(i)] - goal[world.cube_dims(i)]))
                            for i in range(world.cubes)))
    env.close()
    eff, cube, moves = np.array(eff_err), np.array(cube_err), np.array(moves)
    ok = (eff <= tolerance) & (cube <= tolerance)
    return {"policy": policy, "starts": starts, "horizon": h, "tolerance_m": tolerance,
            "effector_error_median_m": float(np.median(eff)), "cube_error_median_m": float(np.median(cube)),
            "success_pct": float(100 * ok.mean()),
            "moving_starts": int(moves.sum()),
            "moving_success_pct": float(100 * ok[moves].mean()) if moves.any() else float("nan")}
