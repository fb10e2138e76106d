"""Guidance: gradients of the plan objectives, applied to the predicted clean plan at each DDIM step.

Goal guidance (paper §C.4.1) J(x) = -Σ_i ||x_i - g||: its gradient moves every frame one unit toward g.
Position guidance (paper eq. 6) J(x) = -min_i ||x_i - s||, smoothed as a soft-min with temperature
`SOFTMIN_TEMPERATURE` (world units) so that the frames near the closest one move too; as the temperature
goes to 0 it is the exact min. Both are analytic in world coordinates, so guidance costs no backward pass
through the network. Each row of a batch has its own kind, target and scale.

The hold projection (our addition, for worlds whose objects move only in a gripper) is applied to the
same predicted clean plan: the network plans increments, so the effector's and a carried cube's
positions drift apart as they are summed along a plan (the cube-single planner's cubes travelled a median
4 cm from the effector, where the data's stay within 1.4 cm 99 % of the time), and a controller that
tracks such an effector never grasps. Drawing the effector onto each moving cube at every DDIM step lets
the network plan the approach and the grasp around it.

The place projection (our addition, for a planner that moves one object to a target) draws the moved
object's first resting place onto its target in the same predicted clean plan, and keeps it there.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from cmctd.diffusion.request import GOAL, Hold, Place

SOFTMIN_TEMPERATURE = 1.0


def ascent_direction(frames: torch.Tensor, targets: torch.Tensor, kinds: torch.Tensor,
                     mask: torch.Tensor | None = None) -> torch.Tensor:
    """∇J at world-coordinate frames [B, T, D] toward targets [B, D]; the objective per row by `kinds`;
    `mask` [B, D] keeps the numbers guidance pulls on (object-wise guidance: one cube's position), the
    distance being measured over those alone."""
    diff = targets.unsqueeze(1) - frames
    if mask is not None:
        diff = diff * mask.unsqueeze(1)
    dist = diff.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    unit = diff / dist
    d = dist.squeeze(-1)
    # soft-min weights scaled so the closest frame moves a full unit, like every frame under goal guidance
    weights = torch.exp(-(d - d.min(dim=1, keepdim=True).values) / SOFTMIN_TEMPERATURE).unsqueeze(-1)
    position = weights * unit
    return torch.where((kinds == GOAL).view(-1, 1, 1), unit, position)


def hold_projection(frames: torch.Tensor, starts: torch.Tensor, hold: Hold) -> torch.Tensor:
    """World frames [B, T, D] after `starts` [B, D] with the holder drawn onto whichever object moves
    (the fastest where several do), as `hold` says; frames where nothing moves near are unchanged."""
    b, t, _ = frames.shape
    full = torch.cat([starts.unsqueeze(1), frames], dim=1)                              # [B, T + 1, D]
    holder = full[..., hold.holder:hold.holder + 3]
    objects = torch.stack([full[..., i:i + 3] for i in hold.objects], dim=2)            # [B, T + 1, n, 3]
    speed = torch.zeros(objects.shape[:3], dtype=frames.dtype, device=frames.device)
    speed[:, 1:-1] = (objects[:, 2:] - objects[:, :-2]).norm(dim=-1) / 2               # central difference
    weight = ((speed - hold.slide) / hold.slide).clamp(0.0, 1.0)                        # 1 at twice `slide`
    if hold.before or hold.after:   # the grasp ahead of a move and the release after it
        span = hold.before + hold.after + 1
        weight = F.max_pool1d(F.pad(weight.transpose(1, 2), (hold.after, hold.before)), span, stride=1).transpose(1, 2)
    strongest, which = weight.max(dim=-1)                                               # [B, T + 1]
    held = torch.gather(objects, 2, which[..., None, None].expand(-1, -1, 1, 3))[:, :, 0]
    shift = strongest.unsqueeze(-1) * (held - holder)                                   # [B, T + 1, 3]
    if hold.smooth > 0:
        r = int(3 * hold.smooth)
        steps = torch.arange(-r, r + 1, dtype=frames.dtype, device=frames.device)
        kernel = torch.exp(-0.5 * (steps / hold.smooth) ** 2)
        kernel = (kernel / kernel.sum()).view(1, 1, -1).repeat(3, 1, 1)
        shift = F.conv1d(F.pad(shift.transpose(1, 2), (r, r), mode="replicate"), kernel, groups=3).transpose(1, 2)
    out = frames.clone()
    out[..., hold.holder:hold.holder + 3] = holder[:, 1:] + shift[:, 1:]                 # the start stays
    return out


def place_projection(frames: torch.Tensor, starts: torch.Tensor, targets: torch.Tensor, place: Place) -> torch.Tensor:
    """World frames [B, T, D] after `starts` [B, D] with the object's first resting place after its lift
    drawn onto `targets` [B, D] (its xyz there) and held to the end, as `place` says (`Place`)."""
    full = torch.cat([starts.unsqueeze(1), frames], dim=1)                               # [B, T + 1, D]
    xyz = full[..., place.obj:place.obj + 3]
    goal = targets[:, place.obj:place.obj + 3]
    step = (xyz[:, 1:] - xyz[:, :-1]).norm(dim=-1)                                       # [B, T]
    travel = torch.cat([torch.zeros_like(step[:, :1]),
                        (step * ((step - place.slide) / place.slide).clamp(0.0, 1.0)).cumsum(dim=1)], dim=1)
    z = xyz[..., 2]
    speed = torch.zeros_like(z)
    speed[:, 1:-1] = (xyz[:, 2:] - xyz[:, :-2]).norm(dim=-1) / 2                         # central difference
    risen = (z - z[:, :1] >= place.lift).cummax(dim=1).values
    placed = risen & (speed < place.slide) & (z <= goal[:, 2:3] + place.rest)
    placed[:, 0] = False
    last_move = (travel >= travel[:, -1:] * 0.999).float().argmax(dim=1)                 # where it last moves
    down = torch.where(placed.any(dim=1), placed.float().argmax(dim=1), last_move)       # [B]
    at = torch.gather(xyz, 1, down.view(-1, 1, 1).expand(-1, 1, 3))                       # [B, 1, 3]
    run = torch.gather(travel, 1, down.view(-1, 1))                                      # [B, 1]
    after = torch.arange(full.shape[1], device=frames.device).view(1, -1) > down.view(-1, 1)
    held = torch.where(after.unsqueeze(-1), at, xyz)
    shifted = held + (travel / run.clamp_min(1e-9)).clamp(max=1.0).unsqueeze(-1) * (goal.unsqueeze(1) - at)
    carried = run.squeeze(-1) > place.lift              # (travel never falls, so the whole run is longer)
    out = frames.clone()
    out[..., place.obj:place.obj + 3] = torch.where(carried.view(-1, 1, 1), shifted, xyz)[:, 1:]
    return out
