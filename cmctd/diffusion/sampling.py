"""The one function that joins model, schedule and guidance: batched guided sampling of plans.

`sample` is the unit every composer calls and the model server later merges across trees: each row
(start, target, guidance scale and kind, optional history) is independent, all randomness is the noise
drawn up front from the caller's generator, and the result is in world coordinates. `denoise` takes that
noise explicitly, so a server can draw each request's noise with the request's own seed, concatenate the
rows and run one batch.
"""

from __future__ import annotations

import numpy as np
import torch

from cmctd.diffusion.guidance import ascent_direction, hold_projection, place_projection
from cmctd.diffusion.model import PlannerModel
from cmctd.diffusion.request import (DEFAULT_JUMP, DEFAULT_STEPS, GUIDE_TOTAL, SampleRequest, make_request,
                                     row_final_push, row_limits)
from cmctd.diffusion.schedule import NUM_LEVELS, DDIMSchedule, alpha_bars

__all__ = ["DEFAULT_JUMP", "DEFAULT_STEPS", "denoise", "draw_noise", "guidance_pushes", "history_frames", "sample"]

_ABAR = alpha_bars(NUM_LEVELS)


def draw_noise(model: PlannerModel, batch: int, rng: np.random.Generator) -> torch.Tensor:
    """The standard-normal noise of `batch` rows: [B, tokens, D * frame_stack]."""
    c = model.config
    return torch.from_numpy(rng.standard_normal((batch, c.tokens, c.state_dim * c.frame_stack)).astype(np.float32))


def history_frames(model: PlannerModel, request: SampleRequest) -> np.ndarray:
    """The k + 1 world frames ending at each start [B, k + 1, D], padded at the front by repeating the
    oldest; rows without history get the start repeated (their token is replaced by noise anyway)."""
    k = model.config.frame_stack
    frames = np.repeat(request.starts[:, None], k + 1, axis=1)
    if request.history is not None:
        hist = request.history[:, -(k + 1):]
        if hist.shape[1] < k + 1:
            hist = np.concatenate([np.repeat(hist[:, :1], k + 1 - hist.shape[1], axis=1), hist], axis=1)
        frames = np.where(request.has_history[:, None, None], hist, frames)
    return frames


def guidance_pushes(total: torch.Tensor, levels: int, final_push: torch.Tensor) -> torch.Tensor:
    """Each row's push at each of a pass's `levels` [B, levels], from the row's push over the whole pass
    `total` [B]: split evenly, or where `final_push` [B] is False evenly over all but the last level.
    The last level's prediction is the plan itself, so a push there is a straight shift the denoiser
    never gets to correct: on the medium model it alone took plain samples through walls 1.5 times as
    often (docs/results.md, issue 29 item 4)."""
    even = (total / levels).view(-1, 1).expand(-1, levels)
    if levels == 1:
        return even
    quiet = torch.cat([(total / (levels - 1)).view(-1, 1).expand(-1, levels - 1), torch.zeros_like(total).view(-1, 1)], 1)
    return torch.where(final_push.view(-1, 1), even, quiet)


@torch.no_grad()
def denoise(model: PlannerModel, request: SampleRequest, noise: torch.Tensor, steps: int = DEFAULT_STEPS,
            jump: int = 1) -> np.ndarray:
    """DDIM (every `jump`-th of `steps` levels) from `noise`; returns plans [B, H + 1, D], start first."""
    c = model.config
    b, dim = len(request), c.state_dim
    norm = model.norm
    schedule = DDIMSchedule(steps, jump)
    starts = torch.as_tensor(request.starts, dtype=torch.float32)
    has_hist = torch.zeros(b, dtype=torch.bool) if request.history is None else torch.as_tensor(request.has_history)
    hist = norm.encode(torch.as_tensor(history_frames(model, request), dtype=torch.float32))
    hist_tok = torch.where(has_hist.view(-1, 1), hist.reshape(b, -1), noise[:, 0])
    hist_level = torch.where(has_hist, 0, NUM_LEVELS - 1).view(-1, 1)
    targets = torch.as_tensor(request.targets, dtype=torch.float32)
    # a goal-conditioned network is told the target's numbers it was trained on (the rows' targets)
    goal = targets[:, list(c.goal_dims)] if c.goal_dims else None
    kinds = torch.as_tensor(request.kinds, dtype=torch.long)
    mask = None if request.mask is None else torch.as_tensor(request.mask, dtype=torch.float32)
    push = guidance_pushes(torch.as_tensor(request.scales, dtype=torch.float32) * GUIDE_TOTAL, len(schedule.levels),
                           torch.as_tensor(row_final_push(request)))                          # [B, levels]
    guided = bool((push != 0).any())
    # the speed limit the planner's knowledge took from the data: every predicted clean plan's per-step
    # increments are projected onto it (guidance would otherwise push plans faster than the agent moves)
    # (with a guidance mask, on the guided numbers alone: the visual worlds bound the estimated position,
    # not the latent after it)
    limits = torch.as_tensor(row_limits(request), dtype=torch.float32)
    bound = norm.increment_bound(limits) if bool(torch.isfinite(limits).any()) else None
    if bound is not None and mask is not None:
        bound = torch.where(mask.unsqueeze(1) > 0, bound, torch.full_like(bound, float("inf")))

    # frames near the start cannot move far (speed limit), so the push grows along the plan: in
    # increments this is an even push of every step toward the target
    ramp = (torch.arange(1, c.horizon + 1, dtype=torch.float32) / c.horizon).view(1, -1, 1)
    x = noise[:, 1:].clone()
    levels = schedule.levels
    for i, level in enumerate(levels):
        tokens = torch.cat([hist_tok.unsqueeze(1), x], dim=1)
        lv = torch.cat([hist_level, torch.full((b, c.plan_tokens), level, dtype=torch.long)], dim=1)
        start_in, world = norm.net_inputs(tokens, starts, c.frame_stack)
        x0 = model.net(tokens, lv, start_in, world, goal)[:, 1:]
        if guided or request.hold is not None or request.place is not None:
            frames = norm.plan_frames(x0.reshape(b, c.horizon, dim), starts)
            if guided:
                frames = frames + push[:, i].view(-1, 1, 1) * ramp * ascent_direction(frames, targets, kinds, mask)
            if request.place is not None:
                frames = place_projection(frames, starts, targets, request.place)
            if request.hold is not None:
                frames = hold_projection(frames, starts, request.hold)
            x0 = norm.encode(torch.cat([starts.unsqueeze(1), frames], dim=1)).reshape(b, c.plan_tokens, -1)
        if bound is not None:
            inc = x0.reshape(b, c.horizon, dim)
            x0 = torch.maximum(torch.minimum(inc, bound), -bound).reshape(b, c.plan_tokens, -1)
        x = schedule.step(x, x0, i, _ABAR)
    plan = norm.plan_frames(x.reshape(b, c.horizon, dim), starts)
    return np.concatenate([request.starts[:, None], plan.double().cpu().numpy()], axis=1)


def sample(model: PlannerModel, starts, targets, scales, kind="goal", *, steps: int = DEFAULT_STEPS,
           jump: int = 1, rng: np.random.Generator, history=None, has_history=None,
           limit: float | None = None, final_push: bool = True) -> np.ndarray:
    """Guided plans [B, H + 1, D] in world coordinates, deterministic in `rng`.

    starts, targets [B, D]; scales [B] (or one number); kind 'goal' or 'position' (or one per row);
    history [B, k, D] world frames ending at each start (the parent's tail) to stitch onto, or None;
    limit: the per-axis step bound plans are projected onto (None: none); final_push: whether guidance
    also pushes on the last level (`guidance_pushes`).
    """
    request = make_request(starts, targets, scales, kind, history, has_history, limit, dim=model.config.state_dim,
                           final_push=final_push)
    return denoise(model, request, draw_noise(model, len(request), rng), steps, jump)
