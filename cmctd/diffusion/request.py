"""What a search asks the denoiser for: `SampleRequest` rows, built without torch.

Trees (and the Ray tree actors, which never load a model) build requests here; `cmctd.diffusion.sampling` turns
them into plans. Each row has its own start, target, guidance scale and kind, and optional history.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

#: Guidance strength: at scale 1 the predicted clean plan's last frame is pushed this many world units
#: along the guidance gradient over one whole pass (split over the DDIM steps by
#: `cmctd.diffusion.sampling.guidance_pushes`; earlier frames get
#: a share growing linearly along the plan). Chosen on the medium model so that the paper's guidance set
#: {0, 0.1, 0.5, 1, 2} spans unguided plans to about half of one-horizon goals reached. Here, torch-free,
#: because requests are built where no model is loaded (the tree actors).
GUIDE_TOTAL = 20.0

#: Default DDIM steps for a full plan, and the jump of fast (jumpy) sampling (every 2nd level: 5).
DEFAULT_STEPS = 10
DEFAULT_JUMP = 2

GOAL = 0
POSITION = 1
KINDS = {"goal": GOAL, "position": POSITION}


def kind_codes(kind, batch: int) -> np.ndarray:
    """'goal' / 'position' / a per-row sequence of either (names or codes) -> [B] int codes."""
    if isinstance(kind, str):
        if kind not in KINDS:
            raise ValueError(f"unknown guidance kind {kind!r}; choose one of: {', '.join(KINDS)}")
        return np.full(batch, KINDS[kind], dtype=np.int64)
    codes = [KINDS[k] if isinstance(k, str) else int(k) for k in kind]
    if len(codes) != batch or any(c not in KINDS.values() for c in codes):
        raise ValueError("per-row guidance kinds must be 'goal' or 'position', one per row")
    return np.asarray(codes, dtype=np.int64)


@dataclass(frozen=True)
class Hold:
    """The hold rule of a world whose objects move only in a gripper (cube envs), applied to every
    predicted clean plan while it is denoised (`cmctd.diffusion.guidance.hold_projection`): wherever an object
    moves faster than `slide` per step (world units), the holder's position is drawn onto it, from
    `before` steps ahead of the move (the grasp) to `after` steps past it (the release), the correction
    smoothed over time by a Gaussian of `smooth` steps so that it bends the holder's path rather than
    making it jump. holder: the first index of the holder's xyz in a state; objects: the first index of
    each object's xyz."""

    holder: int
    objects: tuple[int, ...]
    slide: float
    before: int = 5
    after: int = 2
    smooth: float = 5.0


@dataclass(frozen=True)
class Place:
    """The place rule of a planner that moves one object to a target (the cube move planner), applied to
    every predicted clean plan while it is denoised (`cmctd.diffusion.guidance.place_projection`): where
    the object first comes to rest after its lift, at most `rest` above the target's height (else where
    it last moves), is drawn onto the target, the offset faded in along the path it travelled (slow
    drift not counted), and the object stays there to the plan's end. Plans whose object travels under
    `lift` before that are left alone. Why: a sampled put-down lands within 2 cm of its target in half
    the carries and a resting object drifts as its planned increments sum; told where the object goes,
    the network plans the grasp and the carry around it, as Diffuser plans around an inpainted goal.
    obj: the first index of the object's xyz in a state; lift: how far above its start it must rise
    before it can be placed (world units); slide: the per-step speed under which it is at rest."""

    obj: int
    lift: float
    slide: float
    rest: float


@dataclass(frozen=True)
class SampleRequest:
    """One batch of rows to sample. Shapes: starts, targets [B, D]; scales [B]; history [B, k, D] world
    frames ending at the start (or None); `has_history` [B] says which rows' history is real; `limits`
    [B] the per-axis step bound each row's plan is projected onto while it is denoised (inf: none; the
    planner's knowledge sets it from the dataset, `cmctd.pointmaze.knowledge`); `mask` [B, D] which numbers of a
    state guidance pulls on (None: all; object-wise guidance pulls one cube's position only); `hold` the
    world's hold rule and `place` the place rule (None: none), one each for the whole request.
    `final_push` [B] says which rows are also pushed on the last level (None: all; where False, that
    level's share goes to the others: `cmctd.diffusion.sampling.guidance_pushes`)."""

    starts: np.ndarray
    targets: np.ndarray
    scales: np.ndarray
    kinds: tuple[int, ...]
    history: np.ndarray | None = None
    has_history: np.ndarray | None = None
    limits: np.ndarray | None = None
    mask: np.ndarray | None = None
    hold: Hold | None = None
    place: Place | None = None
    final_push: np.ndarray | None = None

    #: the fields with one entry per row (`take` keeps some rows of each)
    row_fields: ClassVar[tuple[str, ...]] = ("starts", "targets", "scales", "kinds", "history", "has_history",
                                             "limits", "mask", "final_push")

    def __len__(self) -> int:
        return len(self.starts)

    def take(self, rows: np.ndarray) -> "SampleRequest":
        """The same request with only `rows` ([B] bool or indices; the rows a plan cache did not answer)."""
        index = np.arange(len(self))[rows]
        picked = {}
        for name in self.row_fields:
            value = getattr(self, name)
            if value is not None:
                picked[name] = tuple(value[k] for k in index) if isinstance(value, tuple) else np.asarray(value)[index]
        return replace(self, **picked)


def make_request(starts, targets, scales, kind="goal", history=None, has_history=None,
                 limit: float | None = None, dim: int = 2, mask=None, hold: Hold | None = None,
                 place: Place | None = None, final_push: bool = True) -> SampleRequest:
    """Check and normalise the arguments of one request of `dim`-number states (broadcasting a scalar
    scale or kind); `limit` is the per-axis step bound of every row (None: no projection);
    `final_push` whether guidance also pushes on the last level (every row)."""
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, dim)
    b = len(starts)
    targets = np.broadcast_to(np.asarray(targets, dtype=np.float64), (b, dim)).copy()
    scales = np.broadcast_to(np.asarray(scales, dtype=np.float64), (b,)).copy()
    kinds = tuple(kind_codes(kind, b).tolist())
    if history is not None:
        history = np.asarray(history, dtype=np.float64)
        if history.ndim != 3 or history.shape[0] != b or history.shape[2] != dim:
            raise ValueError(f"history must be [B, k, {dim}] with B = {b}, got {history.shape}")
        has_history = np.ones(b, bool) if has_history is None else np.asarray(has_history, bool)
    limits = np.full(b, np.inf if limit is None else float(limit))
    if mask is not None:
        mask = np.broadcast_to(np.asarray(mask, dtype=np.float64), (b, dim)).copy()
    return SampleRequest(starts, targets, scales, kinds, history, has_history, limits, mask, hold, place,
                         None if final_push else np.zeros(b, bool))


def candidates_request(history, target, guidance, n: int, kind="goal", limit: float | None = None,
                       mask=None, final_push: bool = True) -> SampleRequest:
    """`n` candidates from one state toward one target, their scales spread over `guidance`.
    `history` [m, D] is the world frames ending at that state (m = 1: a root with no past); `limit` the
    per-axis step bound (None: none); `mask` the guided numbers of a state (None: all); `final_push`:
    see `make_request`."""
    history = np.asarray(history, dtype=np.float64)
    history = history.reshape(-1, history.shape[-1] if history.ndim > 1 else 2)
    scales = np.resize(np.asarray(guidance, dtype=np.float64), n)
    return make_request(np.repeat(history[-1:], n, 0), target, scales, kind,
                        history=np.repeat(history[None], n, 0), has_history=np.full(n, len(history) > 1),
                        limit=limit, dim=history.shape[-1], mask=mask, final_push=final_push)



def concat_requests(requests: list[SampleRequest], frames: int) -> SampleRequest:
    """One request holding the rows of several (a model server's shared batch). Histories are cut or
    padded at the front to `frames` frames (the model reads only the last k + 1). Always a fresh copy
    (arrays that arrive through Ray are read-only). The requests must share one hold and one place rule
    (one world)."""
    holds, places = {r.hold for r in requests}, {r.place for r in requests}
    if len(holds) > 1 or len(places) > 1:
        raise ValueError(f"requests of one batch have different hold or place rules: {holds}, {places}")
    hist, has = [], []
    for r in requests:
        if r.history is None:
            hist.append(np.repeat(r.starts[:, None], frames, axis=1))
            has.append(np.zeros(len(r), bool))
        else:
            h = r.history[:, -frames:]
            if h.shape[1] < frames:
                h = np.concatenate([np.repeat(h[:, :1], frames - h.shape[1], axis=1), h], axis=1)
            hist.append(h)
            has.append(r.has_history)
    masks = None
    if any(r.mask is not None for r in requests):
        masks = np.concatenate([np.ones(r.starts.shape) if r.mask is None else r.mask for r in requests])
    final = None
    if any(r.final_push is not None for r in requests):
        final = np.concatenate([row_final_push(r) for r in requests])
    return SampleRequest(np.concatenate([r.starts for r in requests]), np.concatenate([r.targets for r in requests]),
                         np.concatenate([r.scales for r in requests]), sum((r.kinds for r in requests), ()),
                         np.concatenate(hist), np.concatenate(has), np.concatenate([row_limits(r) for r in requests]),
                         masks, holds.pop() if holds else None, places.pop() if places else None, final)


def row_limits(request: SampleRequest) -> np.ndarray:
    """The per-row step bounds of `request` ([B]; inf where none)."""
    return np.full(len(request), np.inf) if request.limits is None else np.asarray(request.limits, dtype=np.float64)


def row_final_push(request: SampleRequest) -> np.ndarray:
    """Which rows of `request` guidance also pushes on the last level ([B] bool; all where unset)."""
    return np.ones(len(request), bool) if request.final_push is None else np.asarray(request.final_push, bool)
