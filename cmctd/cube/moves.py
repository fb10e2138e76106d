"""The cube worlds' move-level search (issue 26; the paper's object-wise composition): a search over
one-cube moves on the shared tree (`cmctd.search.tree`), whose plans the controller can track.

A node's plan ends in a cube configuration. Its candidate children are one-cube moves: each cube not
at its goal and free to be grasped (no cube on top) to its goal, when that spot is clear and supported
now, or to one of the temporary spots clear of every goal and every cube (a swap needs one; a stack is
built bottom-up because a goal above an unplaced cube is unsupported). Each move is a plan of the move
planner, a network that models one cube with the arm (the effector's xyz, the gripper's opening, that
cube's xyz: the cube-single state), trained on every cube's share of the play data; every other cube is
held where it stands by construction (`MoveObjective.world_plans`). Plausibility is judged on the whole
configuration over the move (the five tests of `cmctd.cube.reward`, counting only what the plan makes
worse than the real start) and on its ends (which moves are proposed at all). A move ends when its
cube, lifted on the way (`LIFT`), comes to rest supported; the gripper then opens and rises clear
(`RELEASE_OPEN`, `RELEASE_LIFT` planned frames), and the node's plan is cut there, so the next move
starts from a released cube. Progress is the count of cubes not at their goals; a search arrives when
none is left. Successful moves are cached by (cube, start, target) (`cmctd.cube.plan_cache`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import ClassVar

import numpy as np

from cmctd.cube.plan_cache import PlanCache
from cmctd.cube.reward import CUBE_SIZE, LIFT, CubeRules, fast, implausible, lifted, stands_on, supported
from cmctd.cube.world import STATE_GRIP, CubeWorld, state_positions
from cmctd.diffusion.request import GUIDE_TOTAL, Hold, SampleRequest, make_request
from cmctd.search.objective import Recalled
from cmctd.search.reward import PlanScores

#: The move planner's state: effector xyz, gripper opening, the moved cube's xyz.
MOVE_DIM = 7
MOVED = slice(4, 7)
#: A move's placement must end this near (metres) to the spot it was guided to, to count as reaching it.
MOVE_TOLERANCE = 0.02
#: Before a lift: the open gripper goes from the move's start up to a travel height (`GRASP_HOVER` over the
#: highest cube), over the cube, down to `GRASP_HOVER` above it and onto it (`GRASP_DESCEND` frames), then
#: stays there and closes (`GRASP_CLOSE` frames: the data's gripper closes in about 5 steps; OGBench's
#: oracle holds the effector at the cube for 6-7 steps while it closes).
GRASP_HOVER = 0.05
GRASP_DESCEND = 5
GRASP_CLOSE = 8
#: A cube stands still until it is grasped: guidance pulls a plan's early frames a little too, so a
#: sampled cube creeps (up to 5 cm) toward its target before the grasp. The creep is undone, the carried
#: part of the plan shifted back onto the cube's real start and the shift faded out over this many steps.
GRASP_BLEND = 20
#: A move whose cube is off its support, within this distance (metres) of the effector with the gripper
#: at least this closed, begins with the cube in the gripper: no approach (a replanning baseline's next
#: plan after a cut, or a search from a state mid-carry).
IN_HAND = 0.02
GRIPPING = 0.3
#: The re-timed approach and carry move the effector at this share of the data's top speed per step.
APPROACH_SPEED = 0.6
CARRY_SPEED = 0.6
#: Frames a re-timed move may have beyond the sampled plan's.
SLACK = 100
#: After a placement: planned frames in which the gripper opens in place, then in which it rises.
RELEASE_OPEN = 5
RELEASE_LIFT = 5
#: How far (metres) the gripper rises after letting go, and its opening when open (the observation's 0).
CLEARANCE = 0.05
GRIPPER_OPEN = 0.0
#: Temporary spots: a lattice of this pitch over the data's workspace, each at least `SPOT_CLEARANCE`
#: (centre to centre, horizontally) from every goal and every other cube; the `SPOTS` nearest the cube.
SPOT_PITCH = 0.05
SPOT_CLEARANCE = 2.0 * CUBE_SIZE
SPOTS = 2
#: At guidance scale 1 a plan's last frame is pushed this far (metres) toward the move's target (0.1: 7-13 %
#: of cube-double task moves placed within 2 cm of their target, 0.3: 24-34 %, 1.0: 24-30 %).
MOVE_PUSH = 0.3


@dataclass(frozen=True)
class Move:
    """One proposed move: cube `cube` to `target` (world xyz); `to_goal`: the target is its goal."""

    cube: int
    target: tuple[float, float, float]
    to_goal: bool


@dataclass(frozen=True)
class MoveRequest(SampleRequest):
    """Rows of one-cube moves in the move planner's state, with what turning them into the world's plans
    needs: `state` the full planned state they start from [D], `cube` [B] the cube each row moves and
    `goal` [B, 3] where it is guided to."""

    state: np.ndarray | None = None
    cube: np.ndarray | None = None
    goal: np.ndarray | None = None

    row_fields: ClassVar[tuple[str, ...]] = SampleRequest.row_fields + ("cube", "goal")


@dataclass(frozen=True)
class Workspace:
    """Where the data's cubes rest (metres): the xy box temporary spots are drawn from, and the table's
    height, both from the play data (`workspace_of`)."""

    low: tuple[float, float]
    high: tuple[float, float]
    table_z: float

    def lattice(self) -> np.ndarray:
        xs = np.arange(self.low[0], self.high[0] + 1e-9, SPOT_PITCH)
        ys = np.arange(self.low[1], self.high[1] + 1e-9, SPOT_PITCH)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        return np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, self.table_z)], axis=-1)

    def to_dict(self) -> dict:
        return {"low": list(self.low), "high": list(self.high), "table_z": self.table_z}


def workspace_of(cubes: np.ndarray) -> Workspace:
    """The box of the 2nd..98th percentile of resting cubes' xy in play data (cube positions [N, 3]), and
    the table's height (their median z where they rest low)."""
    cubes = np.asarray(cubes, dtype=np.float64).reshape(-1, 3)
    low_z = np.percentile(cubes[:, 2], 5)
    resting = cubes[np.abs(cubes[:, 2] - low_z) < 0.01]
    lo = np.percentile(resting[:, :2], 2, axis=0)
    hi = np.percentile(resting[:, :2], 98, axis=0)
    return Workspace((float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1])), float(np.median(resting[:, 2])))


#: One-move training windows (`move_windows`): each starts 40 to 80 steps before its cube's lift.
WINDOW_LEAD = (40, 80)


def move_windows(states: np.ndarray, horizon: int, lead: tuple[int, int] = WINDOW_LEAD) -> np.ndarray:
    """The move planner's training sequences from one-cube states [E, L, 7] (effector, gripper, a cube):
    for every lift of the cube (its height rising `LIFT` over its lowest of the 20 steps before), the
    `horizon + lead[1] - lead[0]` steps from `lead[1]` before it (or from the episode's reset, if that is
    nearer: a planner that never saw a reset could not move from one), so that a `horizon`-step window
    drawn in it holds the approach, the grasp and the move: [M, horizon + spread, 7]."""
    states = np.asarray(states)
    z = states[..., 6]
    low = np.stack([np.min(z[:, max(0, t - 20): t + 1], axis=1) for t in range(z.shape[1])], axis=1)
    lifted = z - low >= LIFT
    onset = lifted[:, 1:] & ~lifted[:, :-1]
    length = horizon + lead[1] - lead[0]
    out = []
    for e, t in zip(*np.nonzero(onset)):
        first = max(0, t + 1 - lead[1])          # a lift soon after the reset: the window starts there
        if first + length <= states.shape[1]:
            out.append(states[e, first: first + length])
    return np.stack(out) if out else np.zeros((0, length, states.shape[-1]))


def movable(cubes: np.ndarray, rules: CubeRules = CubeRules()) -> np.ndarray:
    """[n]: whether each cube of a configuration [n, 3] can be grasped (no cube stands on it)."""
    return ~stands_on(cubes, rules).any(axis=0)


def clear(cubes: np.ndarray, cube: int, spot: np.ndarray, rules: CubeRules = CubeRules()) -> bool:
    """Whether `cube` may be put at `spot`: no other cube there, and the spot rests on the table or on
    another cube (configuration [n, 3])."""
    after = np.array(cubes, dtype=np.float64)
    after[cube] = spot
    others = np.delete(after, cube, axis=0)
    if (np.linalg.norm(others - spot, axis=-1) < rules.overlap).any():
        return False
    return bool(supported(after, rules)[cube])


def goal_spot(cubes: np.ndarray, cube: int, goal: np.ndarray, tolerance: float,
              rules: CubeRules = CubeRules()) -> np.ndarray | None:
    """Where to put `cube` for its goal: the goal, if clear and supported now; else, for a goal up in a
    stack, the top of the cube standing under it (within `tolerance` of the goal: a lower cube placed a
    few centimetres off its goal carries the next one there); None if neither."""
    if clear(cubes, cube, goal, rules):
        return goal
    for j in range(len(cubes)):
        spot = cubes[j] + np.array([0.0, 0.0, CUBE_SIZE])
        if (j != cube and abs(spot[2] - goal[2]) <= rules.rest and np.linalg.norm(spot[:2] - goal[:2]) <= tolerance
                and clear(cubes, cube, spot, rules)):
            return spot
    return None


def in_the_way(cubes: np.ndarray, goal: np.ndarray, open_: np.ndarray, rules: CubeRules = CubeRules()) -> np.ndarray:
    """[n]: the cubes that keep another from its goal: one on (or overlapping) another unsolved cube's goal
    spot, or one standing on an unsolved cube (which must move before it can be put right)."""
    n = len(cubes)
    on_goal = np.linalg.norm(cubes[:, None] - goal[None], axis=-1) < rules.overlap            # [i, j]: i on j's goal
    on_goal &= ~np.eye(n, dtype=bool) & open_[None]
    return on_goal.any(axis=1) | (stands_on(cubes, rules) & open_[None]).any(axis=1)


def propose(cubes: np.ndarray, goal: np.ndarray, tolerance: float, workspace: Workspace,
            rules: CubeRules = CubeRules(), widen: bool = False) -> list[Move]:
    """The children of a configuration: each unsolved, graspable cube whose goal is ready (`goal_spot`:
    clear and supported now) to its goal; if none is, each graspable cube in the way (`in_the_way`; if
    none is, each unsolved graspable cube) to its `SPOTS` nearest temporary spots. Temporary moves beside a
    ready goal move only spread a search over moves that bring no cube home (the oracle's order); with
    `widen` they are offered after them (`MoveObjective.request`: a state asked for again)."""
    cubes = np.asarray(cubes, dtype=np.float64)
    open_ = np.linalg.norm(cubes - goal, axis=-1) > tolerance
    free = movable(cubes, rules)
    to_goal = []
    for i in np.flatnonzero(open_ & free):
        spot = goal_spot(cubes, i, goal[i], tolerance, rules)
        if spot is not None:
            to_goal.append(Move(int(i), tuple(map(float, spot)), True))
    if to_goal and not widen:
        return to_goal
    movers = np.flatnonzero(free & in_the_way(cubes, goal, open_, rules))
    if not len(movers):
        movers = np.flatnonzero(open_ & free)
    lattice = workspace.lattice()
    to_spot = []
    for i in movers:
        keep = np.ones(len(lattice), bool)
        for p in np.concatenate([goal, np.delete(cubes, i, axis=0)]):
            keep &= np.linalg.norm(lattice[:, :2] - p[:2], axis=-1) >= SPOT_CLEARANCE
        spots = lattice[keep]
        spots = spots[np.argsort(np.linalg.norm(spots[:, :2] - cubes[i, :2], axis=-1), kind="stable")]
        to_spot += [Move(int(i), tuple(map(float, s)), False) for s in spots[:SPOTS]]
    return to_goal + to_spot


def move_ends(cube_path: np.ndarray, support: np.ndarray, rules: CubeRules = CubeRules()) -> np.ndarray:
    """[B]: the step at which each move's cube (paths [B, T, 3]) is placed: lifted `LIFT` above its start,
    then at rest and supported (`support` [B, T]); -1 if never."""
    still = ~fast(cube_path[:, :, None], rules)[..., 0]
    placed = lifted(cube_path[..., 2]) & still & support
    return np.where(placed.any(axis=1), placed.argmax(axis=1), -1)


class MoveObjective:
    """The goal: every cube at its position in `spec.target`, reached one move at a time (module
    docstring). `model_dim` is the move planner's (7); plans the tree sees are the world's."""

    bounded = True

    def __init__(self, knowledge, spec, workspace: Workspace, cache: PlanCache | None = None):
        self.knowledge = knowledge
        self.world: CubeWorld = knowledge.world
        self.spec = spec
        self.workspace = workspace
        self.cache = cache
        self.rules: CubeRules = knowledge.rules
        self.dim = self.world.state_dim
        self.goal = np.asarray(spec.target, dtype=np.float64).reshape(self.world.cubes, 3)
        self.tolerance = spec.tolerance
        self.release = RELEASE_OPEN + RELEASE_LIFT
        self._asked: dict[tuple, int] = {}              # requests per state (`request`)

    # ---- configurations -------------------------------------------------------------------------
    def cubes_of(self, states: np.ndarray) -> np.ndarray:
        return self.world.state_cubes(states)

    def moves(self, state: np.ndarray, widen: bool = False) -> list[Move]:
        return propose(self.cubes_of(state), self.goal, self.tolerance, self.workspace, self.rules, widen)

    def project(self, states: np.ndarray, cube: int) -> np.ndarray:
        """World states [..., D] as the move planner's [..., 7] for `cube`."""
        states = np.asarray(states, dtype=np.float64)
        return np.concatenate([states[..., :4], states[..., self.world.cube_dims(cube)]], axis=-1)

    # ---- the seam the tree calls ----------------------------------------------------------------
    def request(self, history: np.ndarray, n: int) -> MoveRequest:
        history = np.asarray(history, dtype=np.float64).reshape(-1, self.dim)
        state = history[-1]
        # asked for again from this state in this search (a node's retry after its goal moves found nothing,
        # or its expansion after a rollout from it): temporary spots too
        key = tuple(np.round(state, 3))
        self._asked[key] = self._asked.get(key, 0) + 1
        moves = self.moves(state, widen=self._asked[key] > 1) or [Move(i, tuple(map(float, self.cubes_of(state)[i])), False)
                                      for i in range(self.world.cubes)]
        return self.move_request(history, moves, n)

    def move_request(self, history: np.ndarray, moves: list[Move], n: int) -> MoveRequest:
        """`n` candidates from the last of `history` [m, D], spread over `moves` x the guidance set."""
        history = np.asarray(history, dtype=np.float64).reshape(-1, self.dim)
        state = history[-1]
        levels = np.asarray(self.spec.guidance, dtype=np.float64)
        picks = [(m, s) for m in moves for s in levels]
        rows = [picks[k % len(picks)] for k in range(n)]
        cube = np.array([m.cube for m, _ in rows])
        goal = np.array([m.target for m, _ in rows], dtype=np.float64)
        hist = np.stack([self.project(history, int(i)) for i in cube])
        starts = hist[:, -1]
        targets = starts.copy()
        targets[:, MOVED] = goal
        mask = np.zeros((n, MOVE_DIM))
        mask[:, MOVED] = 1.0
        scales = np.array([s for _, s in rows]) * MOVE_PUSH / GUIDE_TOTAL
        base = make_request(starts, targets, scales, "goal", history=hist, has_history=np.full(n, len(history) > 1),
                            limit=None, dim=MOVE_DIM, mask=mask,
                            hold=Hold(holder=0, objects=(MOVED.start,), slide=self.rules.slide)
                            if self.knowledge.hold else None, place=self.knowledge.place_rule(MOVED.start),
                            final_push=self.spec.final_push)
        return MoveRequest(**{f.name: getattr(base, f.name) for f in fields(base)}, state=state, cube=cube, goal=goal)

    def world_plans(self, plans: np.ndarray, request: MoveRequest) -> np.ndarray:
        """Move plans [B, T, 7] as world plans [B, T + `SLACK`, D]: every other cube held at the request's
        state, each move re-timed for the controller (`retime`), padded with its last frame."""
        plans = np.asarray(plans, dtype=np.float64)
        b, t, _ = plans.shape
        length = t + SLACK
        out = np.repeat(np.repeat(request.state[None, None], length, axis=1), b, axis=0)
        for row, i in enumerate(request.cube):
            full = np.repeat(request.state[None], t, axis=0)
            full[:, :4] = plans[row, :, :4]
            full[:, self.world.cube_dims(int(i))] = plans[row, :, MOVED]
            move = self.retime(full, int(i), request.goal[row])[:length]
            out[row, : len(move)] = move
            out[row, len(move):] = move[-1]
        return out

    def retime(self, plan: np.ndarray, cube: int, target: np.ndarray | None = None) -> np.ndarray:
        """One move `plan` [T, D] of `cube` made so that a controller can follow it. The model plans where
        the cube goes: the carry, from its lift to its first placement (`move_ends`), keeps its path, its
        timing re-drawn at `CARRY_SPEED` of the data's top speed; the cube stands at its start until then
        (a sampled cube creeps a few centimetres toward its target under guidance; the creep is taken out
        of the carry, fading over `GRASP_BLEND` steps). Before the carry the open gripper goes up to a
        travel height, over the cube and onto it (`APPROACH_SPEED`) and closes there (`GRASP_CLOSE`
        frames); after it, it opens and rises clear (`RELEASE_OPEN`, `RELEASE_LIFT`). In the carry the
        effector holds the cube: a sampled effector strays from its cube by centimetres where the cube is
        put down, which the real gripper, carrying the cube, cannot. A placement within `MOVE_TOLERANCE`
        of `target` is drawn onto it, the offset faded in along the carry (a cube put 2 cm off the one
        under it falls off the stack). A plan whose cube is never lifted, or never put down, is returned as
        sampled (the score finds no move in it)."""
        dims = self.world.cube_dims(cube)
        carried = fast(plan[None, :, None, dims], self.rules)[0, :, 0]
        if not carried.any():
            return plan
        lift = int(carried.argmax())
        plan = plan.copy()
        start = plan[0, dims].copy()
        drift = start - plan[lift, dims]
        plan[:lift, dims] = start
        fade = np.clip(1.0 - np.arange(len(plan) - lift) / GRASP_BLEND, 0.0, 1.0)[:, None]
        plan[lift:, dims] += fade * drift
        plan[lift:, :3] += fade * drift
        cubes = self.cubes_of(plan)
        placed = int(move_ends(cubes[None, :, cube], supported(cubes, self.rules)[None, :, cube], self.rules)[0])
        if placed < 0:
            return plan
        frame = plan[0].copy()
        speed = self.knowledge.speed
        in_hand = (np.linalg.norm(frame[:3] - start) <= IN_HAND and frame[STATE_GRIP] >= GRIPPING
                   and not supported(cubes[:1], self.rules)[0, cube])
        if in_hand:                                 # a move that begins with the cube up in the gripper
            lift = 0
        travel = max(frame[2], cubes[0, :, 2].max() + CUBE_SIZE / 2 + GRASP_HOVER)
        hover = start + np.array([0.0, 0.0, GRASP_HOVER])
        parts = [plan[:1]]
        for a, b, n in () if in_hand else ((frame[:3], np.r_[frame[:2], travel], None), (np.r_[frame[:2], travel], np.r_[start[:2], travel], None),
                        (np.r_[start[:2], travel], hover, None), (hover, start, GRASP_DESCEND)):
            n = n or int(np.ceil(np.linalg.norm(b - a) / (APPROACH_SPEED * speed)))
            if n > 0:
                seg = np.repeat(frame[None], n, axis=0)
                seg[:, :3] = a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a)
                seg[:, STATE_GRIP] = GRIPPER_OPEN
                parts.append(seg)
        closed = float(np.median(plan[lift: placed + 1, STATE_GRIP]))
        close = np.repeat(frame[None], GRASP_CLOSE, axis=0)
        close[:, :3] = start
        close[:, STATE_GRIP] = np.linspace(GRIPPER_OPEN, closed, GRASP_CLOSE + 1)[1:]
        if not in_hand:
            parts.append(close)
        carry = plan[lift: placed + 1].copy()
        arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(carry[:, dims], axis=0), axis=-1))]
        if target is not None and np.linalg.norm(carry[-1, dims] - target) <= MOVE_TOLERANCE:
            carry[:, dims] += (arc / max(arc[-1], 1e-9))[:, None] * (np.asarray(target) - carry[-1, dims])
        carry[:, :3] = carry[:, dims]
        n = max(1, int(np.ceil(arc[-1] / (CARRY_SPEED * speed))))
        at = np.linspace(0.0, arc[-1], n + 1)[1:]
        parts.append(np.stack([np.interp(at, arc, carry[:, k]) for k in range(carry.shape[1])], axis=-1))
        last = parts[-1][-1].copy()
        release = np.repeat(last[None], RELEASE_OPEN + RELEASE_LIFT, axis=0)
        release[:RELEASE_OPEN, STATE_GRIP] = np.linspace(last[STATE_GRIP], GRIPPER_OPEN, RELEASE_OPEN + 1)[1:]
        release[RELEASE_OPEN:, STATE_GRIP] = GRIPPER_OPEN
        release[RELEASE_OPEN:, 2] = last[2] + np.linspace(0.0, CLEARANCE, RELEASE_LIFT + 1)[1:]
        parts.append(release)
        return np.concatenate(parts)

    def placements(self, plans: np.ndarray, cube: np.ndarray) -> np.ndarray:
        """[B]: where each world plan's moved cube is first put down (`move_ends`)."""
        cubes = self.cubes_of(plans)                                             # [B, T, n, 3]
        rows = np.arange(len(plans))
        return move_ends(cubes[rows, :, cube], supported(cubes, self.rules)[rows, :, cube], self.rules)

    def moved_cube(self, plans: np.ndarray) -> np.ndarray:
        """[B]: the cube each world plan moves (the others stand still by construction)."""
        cubes = self.cubes_of(plans)
        return np.abs(cubes - cubes[:, :1]).max(axis=(1, 3)).argmax(axis=-1)

    def score(self, plans: np.ndarray, request: SampleRequest) -> PlanScores:
        plans = np.asarray(plans, dtype=np.float64)
        b, t, _ = plans.shape
        cube = self.moved_cube(plans)
        placed = self.placements(plans, cube)
        cubes = self.cubes_of(plans)
        if isinstance(request, MoveRequest) and len(plans) == len(request):      # else a recalled move
            there = np.linalg.norm(cubes[np.arange(b), np.maximum(placed, 0), cube] - request.goal, axis=-1)
            placed = np.where(there <= MOVE_TOLERANCE, placed, -1)           # put down where it was guided
        end = np.where((placed >= 0) & (placed + self.release <= t - 1), placed + self.release, -1)
        bad = np.zeros((b, t), dtype=bool)
        for verdict in implausible(cubes, self.rules, effector=plans[..., :3]).values():
            bad |= verdict & ~verdict[:, :1]              # what the plan makes worse than the real start
        positions = state_positions(plans)
        bad[:, 1:] |= np.abs(np.diff(positions, axis=1)).max(axis=-1) > self.knowledge.warp
        upto = np.where(end >= 0, end, t - 1)
        valid = (end >= 0) & ~(bad & (np.arange(t)[None] <= upto[:, None])).any(axis=1)
        last = cubes[np.arange(b), upto]                                          # [B, n, 3]
        left = (np.linalg.norm(last - self.goal, axis=-1) > self.tolerance).sum(axis=-1)
        arrival = np.where(valid & (left == 0), end, -1)
        reward = np.where(arrival >= 0, (t - 1 - arrival) / (t - 1), 0.0)
        final = left + 1e-3 * upto / t                    # fewer cubes left, then the quicker move
        return PlanScores(reward, valid, arrival, final, final, end=np.where(end >= 0, end, t - 1))

    def positions(self, states: np.ndarray) -> np.ndarray:
        return state_positions(states)

    def distance(self, states: np.ndarray) -> np.ndarray:
        cubes = self.cubes_of(states)
        return (np.linalg.norm(cubes - self.goal, axis=-1) > self.tolerance).sum(axis=-1).astype(np.float64)

    def reaches(self, frames: np.ndarray) -> bool:
        return bool((self.distance(np.asarray(frames).reshape(-1, self.dim)) == 0).any())

    # ---- the plan cache -------------------------------------------------------------------------
    def recall(self, request: SampleRequest) -> Recalled | None:
        """The request's rows whose move (its cube, from that cube's start, to its target) is stored, each
        answered by the stored move rebuilt from the request's state (`replay`: the other cubes and the arm
        may be anywhere); the other moves' rows are still sampled. The tree scores a recalled move like a
        sampled one, so a carry that now passes through a cube is no child. None without a cache or a
        match."""
        if self.cache is None or not isinstance(request, MoveRequest):
            return None
        state = request.state
        found: dict[tuple, np.ndarray | None] = {}
        rows = []
        for cube, target in zip(request.cube, request.goal):
            move = (int(cube), tuple(np.round(target, 6)))
            if move not in found:
                stored = self.cache.find(move[0], state[self.world.cube_dims(move[0])], target)
                found[move] = None if stored is None else self.replay(stored.plan, state, move[0], target)
                self.cache.hits += stored is not None
            rows.append(found[move])
        return Recalled.of(request, rows)

    def replay(self, plan: np.ndarray, state: np.ndarray, cube: int, target: np.ndarray) -> np.ndarray:
        """A move `plan` [T, D] of `cube` made again from `state` [D]: from its lift on, shifted by the
        cube's offset to its start there, the other cubes at `state`'s, re-timed from `state`, its last
        frame held a little (the score finds the placement a frame or so after the re-timing put it)."""
        dims = self.world.cube_dims(cube)
        lift = int(fast(plan[None, :, None, dims], self.rules)[0, :, 0].argmax())
        carry = plan[lift:].copy()
        shift = state[dims] - plan[0, dims]
        carry[:, dims] += shift
        carry[:, :3] += shift
        for j in range(self.world.cubes):
            if j != cube:
                carry[:, self.world.cube_dims(j)] = state[self.world.cube_dims(j)]
        move = self.retime(np.concatenate([state[None], carry]), cube, target)
        return np.concatenate([move, np.repeat(move[-1:], self.release, axis=0)])   # held, as `world_plans` pads

    def remember(self, plans: np.ndarray, request: SampleRequest, scores: PlanScores) -> None:
        """Store every valid sampled move whose cube ends within `MOVE_TOLERANCE` of where it was guided,
        keyed by the cube's start."""
        if self.cache is None or not isinstance(request, MoveRequest) or len(plans) != len(request):
            return
        for row in np.flatnonzero(scores.valid):
            i = int(request.cube[row])
            kept = scores.kept(plans, row)
            dims = self.world.cube_dims(i)
            if np.linalg.norm(kept[-1, dims] - request.goal[row]) <= MOVE_TOLERANCE:
                self.cache.add(i, kept, request.goal[row], key=kept[0, dims])

    def stats(self) -> dict:
        return self.cache.stats() if self.cache is not None else {}
