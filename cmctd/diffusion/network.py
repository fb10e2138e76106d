"""The denoising network: a small transformer over frame-stacked state tokens with a noise level per token.

A sample is `1 + plan_tokens` tokens of `frame_stack` frames of `state_dim` numbers each (PointMaze: xy), all relative to the current state
s0 (so the plan's start is implicit) and z-scored. Token 0 is the history (the frames up to and including
s0: the parent plan's tail when stitching, fully noised "unknown" for a root plan); tokens 1.. are the
plan. Each token gets its own noise-level embedding (Diffusion Forcing), so a clean history conditions a
noisy plan. The absolute start, normalised, is a conditioning vector added to every token, because the
walls depend on where the plan is; each token also sees Fourier features of its frames' absolute
positions and, in a maze (`grid_dim` > 0, xy states), features read (bilinearly) from a learned grid
over the maze at `grid_cell` resolution, because walls are a high-frequency function of position that a
small network learns slowly from coordinates alone: the grid is the network's memory of the map (it
reads a state's first two numbers: the visual worlds' states start with the estimated position). With
`offsets` (cube worlds: effector-cube and cube-cube pairs), each frame also carries the offsets between
pairs of 3-d positions in it, raw and as Fourier features: whether a cube may move depends on where the
gripper is relative to it, a difference of two absolute positions that a small network reads slowly
from their separate features. The network predicts x0.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np
import torch
from torch import nn


def grid_extent(positions: np.ndarray, margin: float = 0.1) -> tuple[float, float, float, float]:
    """The rectangle (x_lo, y_lo, x_hi, y_hi) a planner's map grid covers: the dataset's positions [..., 2]
    with `margin` of their span on every side (learned from the data, never from the env map)."""
    positions = np.asarray(positions).reshape(-1, 2)
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    lo, hi = lo - margin * (hi - lo), hi + margin * (hi - lo)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


@dataclass(frozen=True)
class NetConfig:
    """Architecture and data layout; stored in checkpoints and rebuilt from them."""

    frame_stack: int = 10
    plan_tokens: int = 10
    #: numbers per frame (PointMaze: x, y)
    state_dim: int = 2
    d_model: int = 128
    layers: int = 4
    heads: int = 4
    ffn: int = 256
    dropout: float = 0.0
    fourier: int = 4
    #: longest Fourier period of the position features, in world units (PointMaze: two maze cells)
    fourier_period: float = 16.0
    #: world rectangle (x_lo, y_lo, x_hi, y_hi) the feature grid covers, its cell size and channels
    extent: tuple[float, float, float, float] = (-6.0, -6.0, 30.0, 30.0)
    grid_cell: float = 1.0
    #: channels of the learned map grid (0: none); it reads a state's first two numbers as xy (PointMaze's
    #: position, the visual worlds' estimated position)
    grid_dim: int = 8
    #: pairs (a, b) of first dims of 3-d positions in a frame whose offset frame[a:a+3] - frame[b:b+3]
    #: the network sees (cube worlds: each cube against the effector and against the other cubes)
    offsets: tuple[tuple[int, int], ...] = ()
    #: longest Fourier period of the offset features (world units)
    offset_period: float = 0.4
    #: dims of the plan's last frame the network is conditioned on (the goal; () for none)
    goal_dims: tuple[int, ...] = ()

    @property
    def horizon(self) -> int:
        """Env steps a plan covers (frames after s0)."""
        return self.frame_stack * self.plan_tokens

    @property
    def tokens(self) -> int:
        return 1 + self.plan_tokens

    @property
    def offset_features(self) -> int:
        """Input numbers per frame from `offsets`: the offset scaled by 1 / `offset_period`, and its
        Fourier features."""
        return len(self.offsets) * 3 * (1 + 2 * self.fourier)

    @property
    def goal_features(self) -> int:
        """Numbers of the goal input (`goal_dims`): its offset from s0 scaled by 1 / `offset_period` and
        its Fourier features, and the Fourier features of its absolute position."""
        return len(self.goal_dims) * (1 + 4 * self.fourier)

    def extends(self, other: "NetConfig") -> bool:
        """Whether this network is `other` with offset features or a goal input added (a warm start copies
        `other`'s weights and gives the new inputs zero weights, so it starts as the same function)."""
        if self == other:
            return False
        bare = self
        if bare.offsets and not other.offsets:
            bare = replace(bare, offsets=(), offset_period=other.offset_period)
        if bare.goal_dims and not other.goal_dims:
            bare = replace(bare, goal_dims=())
        return bare == other

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, raw: dict) -> "NetConfig":
        """The config a checkpoint's JSON stores (lists back to tuples; fields added since default)."""
        return cls(**{**raw, "extent": tuple(raw["extent"]),
                      "offsets": tuple(tuple(int(i) for i in pair) for pair in raw.get("offsets", ())),
                      "goal_dims": tuple(int(i) for i in raw.get("goal_dims", ()))})


def level_embedding(levels: torch.Tensor, dim: int) -> torch.Tensor:
    """Sinusoidal embedding of integer noise levels [...] -> [..., dim]."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float32) / half)
    angles = levels.float().unsqueeze(-1) * freqs
    return torch.cat([angles.sin(), angles.cos()], dim=-1)


def fourier_features(xy: torch.Tensor, count: int, period: float) -> torch.Tensor:
    """sin/cos of world positions [..., D] at periods period, period/2, ...: [..., 2 * D * count]."""
    freqs = 2 * math.pi / period * 2.0 ** torch.arange(count, dtype=torch.float32)
    angles = (xy.unsqueeze(-1) * freqs).flatten(-2)
    return torch.cat([angles.sin(), angles.cos()], dim=-1)


class Denoiser(nn.Module):
    """x0-prediction transformer: (noisy tokens [B, N, Dk], levels [B, N], start [B, D], world frames
    [B, N, k, D] implied by the noisy tokens, with `goal_dims` the goal [B, len(goal_dims)]) -> x0
    [B, N, Dk]."""

    def __init__(self, config: NetConfig):
        super().__init__()
        self.config = config
        dim = config.state_dim
        if config.grid_dim and dim < 2:
            raise ValueError("a map grid reads a state's first two numbers as xy (state_dim >= 2)")
        width = dim * config.frame_stack
        d = config.d_model
        self.inp = nn.Linear(width + config.frame_stack * (2 * dim * config.fourier + config.grid_dim
                                                           + config.offset_features), d)
        if config.grid_dim:
            x_lo, y_lo, x_hi, y_hi = config.extent
            cols = int(math.ceil((x_hi - x_lo) / config.grid_cell)) + 1
            rows = int(math.ceil((y_hi - y_lo) / config.grid_cell)) + 1
            self.grid = nn.Parameter(torch.zeros(1, config.grid_dim, rows, cols))
            nn.init.normal_(self.grid, std=0.1)
        self.pos = nn.Parameter(torch.zeros(config.tokens, d))
        self.level = nn.Sequential(nn.Linear(d, d), nn.SiLU(), nn.Linear(d, d))
        self.start = nn.Sequential(nn.Linear(dim, d), nn.SiLU(), nn.Linear(d, d))
        if config.goal_dims:
            self.goal = nn.Sequential(nn.Linear(config.goal_features, d), nn.SiLU(), nn.Linear(d, d))
            nn.init.zeros_(self.goal[2].weight)           # starts as the network without a goal input
            nn.init.zeros_(self.goal[2].bias)
        layer = nn.TransformerEncoderLayer(d, config.heads, config.ffn, config.dropout, activation="gelu",
                                           batch_first=True, norm_first=True)
        self.body = nn.TransformerEncoder(layer, config.layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(d)
        self.out = nn.Linear(d, width)
        nn.init.normal_(self.pos, std=0.02)

    def map_features(self, world: torch.Tensor) -> torch.Tensor:
        """Learned grid features at world frames [B, N, k, 2] -> [B, N, k * grid_dim] (zero outside)."""
        x_lo, y_lo, x_hi, y_hi = self.config.extent
        lo = torch.tensor([x_lo, y_lo])
        hi = torch.tensor([x_hi, y_hi])
        uv = (world - lo) / (hi - lo) * 2 - 1                        # grid_sample's [-1, 1] frame
        b, n, k, _ = world.shape
        feats = nn.functional.grid_sample(self.grid.expand(b, -1, -1, -1), uv.reshape(b, n * k, 1, 2),
                                          align_corners=True, padding_mode="zeros")
        return feats.squeeze(-1).permute(0, 2, 1).reshape(b, n, k * self.config.grid_dim)

    def offset_features(self, world: torch.Tensor) -> torch.Tensor:
        """Offsets between the configured position pairs at world frames [B, N, k, D] -> [B, N, k * F]."""
        rel = torch.stack([world[..., a:a + 3] - world[..., b:b + 3] for a, b in self.config.offsets], dim=-2)
        period = self.config.offset_period
        feats = torch.cat([rel / period, fourier_features(rel, self.config.fourier, period)], dim=-1)
        return feats.flatten(-3)

    def goal_input(self, goal: torch.Tensor, world: torch.Tensor) -> torch.Tensor:
        """The goal's features [B, d_model] (`NetConfig.goal_features`), its offset taken from s0 (the last
        frame of the history token in `world`)."""
        c = self.config
        dims = list(c.goal_dims)
        rel = goal - world[:, 0, -1, dims]
        feats = torch.cat([rel / c.offset_period, fourier_features(rel, c.fourier, c.offset_period),
                           fourier_features(goal, c.fourier, c.fourier_period)], dim=-1)
        return self.goal(feats)

    def load_extended(self, state: dict, old: NetConfig) -> None:
        """Load the weights of network `old`, which this one `extends`: the new offset inputs get zero
        weights and a new goal input a zero output layer, so the output is unchanged until training uses
        them."""
        if not self.config.extends(old):
            raise ValueError(f"network {self.config} does not extend {old}")
        merged = self.state_dict()
        for key, value in state.items():
            if key == "inp.weight":
                grown = torch.zeros_like(self.inp.weight)
                grown[:, :value.shape[1]] = value     # the offset inputs come after all the old ones
                value = grown
            merged[key] = value
        self.load_state_dict(merged)

    def forward(self, x: torch.Tensor, levels: torch.Tensor, start: torch.Tensor,
                world: torch.Tensor, goal: torch.Tensor | None = None) -> torch.Tensor:
        feats = [x, fourier_features(world, self.config.fourier, self.config.fourier_period).flatten(-2)]
        if self.config.grid_dim:
            feats.append(self.map_features(world[..., :2]))
        if self.config.offsets:
            feats.append(self.offset_features(world))
        h = self.inp(torch.cat(feats, dim=-1)) + self.pos + self.level(level_embedding(levels, self.config.d_model))
        h = h + self.start(start).unsqueeze(1)
        if self.config.goal_dims:
            if goal is None:
                raise ValueError("this network is goal-conditioned: it needs the goal of every row")
            h = h + self.goal_input(goal, world).unsqueeze(1)
        return self.out(self.norm(self.body(h)))
