"""What a cube planner knows of its world, and the object-wise objective its search trees pursue.

Everything here comes from the play dataset through the trained model (`PlannerModel.info["speed"]`:
how far the data's effector and cubes ever move in one env step) and from the planned states
themselves (`cmctd.cube.reward`); nothing is read from the simulator. `CubeKnowledge.objective` is the
`cmctd.search.objective.Objective` a `cmctd.search.tree.SearchTree` asks for, so the Online Composer's tree is the
PointMaze one.

Object-wise guidance (paper, appendix on robot arm manipulation; after MCTD): each candidate plan is
guided to move one cube, the candidates of an expansion spread over the cubes not yet at their goals
and over the guidance set; guidance pulls only that cube's position (`SampleRequest.mask`) toward its
goal, so the arm's part of the plan (reaching the cube, grasping, letting go) is the model's own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cmctd.cube.world import CubeWorld, state_positions
from cmctd.cube.reward import LIFT, CubeRules, implausible, lifted
from cmctd.pointmaze.knowledge import content_key
from cmctd.cube.plan_cache import PlanCache
from cmctd.cube.moves import MoveObjective, Workspace
from cmctd.diffusion.request import GUIDE_TOTAL, Hold, Place, SampleRequest, make_request
from cmctd.search.objective import Recalled
from cmctd.search.reward import PlanScores

#: The paper's object-wise guidance set.
CUBE_GUIDANCE = (1.0, 2.0, 4.0)
#: At guidance scale 1 a plan's last frame is pushed this far (metres) toward the guided cube's goal over
#: one sampling pass (the request's scales are in `cmctd.diffusion.request.GUIDE_TOTAL` units, PointMaze's).
CUBE_PUSH = 0.1
#: A step of the effector or a cube above this many times the data's top speed is a warp.
WARP_SLACK = 1.25


@dataclass(frozen=True, eq=False)
class CubeKnowledge:
    """world: the cube world; speed: the data's top per-step displacement of the effector and the cubes
    (metres, per axis); rules: the plausibility thresholds; hold: whether plans are sampled under the
    hold rule (`hold_rule`; off is the ablation); place: whether one-cube moves are sampled under the
    place rule (`place_rule`; off is the ablation); plan_cache: whether a search reuses the
    one-cube moves it solved before (`cmctd.cube.plan_cache`, the paper's; off by default since the
    move planner is conditioned on its target, which solved as many runs without it in the same time); key: a content hash
    (workers cache by it)."""

    world: CubeWorld
    speed: float
    rules: CubeRules = CubeRules()
    hold: bool = True
    plan_cache: bool = False
    place: bool = True
    mode: str = "data"
    key: str = ""
    source: str = ""
    workspace: "Workspace | None" = None

    @classmethod
    def from_model(cls, world: CubeWorld, model, hold: bool = True, plan_cache: bool = False,
                   place: bool = True) -> "CubeKnowledge":
        """What the planner checkpoint `model` learned (the data's top speed; a move planner's workspace)."""
        speed = float(model.info["speed"])
        key = content_key("cube-knowledge", world.name, speed, hold, place, model.content_hash)
        space = model.info.get("workspace")
        workspace = None if space is None else Workspace(tuple(space["low"]), tuple(space["high"]),
                                                         float(space["table_z"]))
        return cls(world, speed, hold=hold, plan_cache=plan_cache, place=place, key=key,
                   source=f"planner checkpoint {model.content_hash[:12]}", workspace=workspace)

    @property
    def world_name(self) -> str:
        return self.world.name

    @property
    def label(self) -> str:
        return "data: learned from the play dataset"

    @property
    def privileged(self) -> bool:
        return False

    @property
    def paper_agent(self) -> bool:
        return False           # the cube worlds have data knowledge alone

    @property
    def warp(self) -> float:
        return WARP_SLACK * self.speed

    @property
    def step_limit(self) -> float | None:
        return None            # positions and the gripper opening have different units: no projection

    @property
    def hold_rule(self) -> Hold | None:
        """A cube moves only in the gripper: while one moves faster than the untouched test's `slide`
        (what the data's carried cubes do), the effector is drawn onto it (`cmctd.diffusion.guidance.hold_projection`).
        None when `hold` is off."""
        if not self.hold:
            return None
        cubes = tuple(self.world.cube_dims(i).start for i in range(self.world.cubes))
        return Hold(holder=0, objects=cubes, slide=self.rules.slide)

    def place_rule(self, obj: int) -> Place | None:
        """A one-cube move puts its cube down on the move's target and leaves it there: where the cube
        (first index `obj` of a move state's xyz) first rests after its lift is drawn onto the target
        (`cmctd.diffusion.guidance.place_projection`), with the reward's lift and rest thresholds. None
        when `place` is off."""
        if not self.place:
            return None
        return Place(obj=obj, lift=LIFT, slide=self.rules.slide, rest=self.rules.rest)

    def describe(self) -> dict:
        return {"mode": self.mode, "label": self.label, "privileged": False, "source": self.source,
                "key": self.key, "speed": round(self.speed, 6), "warp": round(self.warp, 6), "hold": self.hold,
                "place": self.place, "plan_cache": self.plan_cache, "search": "moves" if self.moves else "plans",
                **({"workspace": self.workspace.to_dict()} if self.workspace is not None else {})}

    def executed_steps(self, plan: np.ndarray, planned: int) -> int:
        """The plan's own steps (`planned`): it is executed on its own schedule."""
        return planned

    def shortcut(self, plan: np.ndarray) -> np.ndarray:
        """The plan to execute: as planned (a cube plan's timing is the controller's schedule)."""
        return np.asarray(plan, dtype=np.float64)

    @property
    def moves(self) -> bool:
        """Whether the planner is the move planner (one cube with the arm) searched move by move
        (`cmctd.cube.moves`), rather than a network over the whole configuration."""
        return self.workspace is not None

    def objective(self, spec) -> "CubeObjective | MoveObjective":
        """The search's goal, with a plan cache of its own if the cache is on. Not the episode's: a search
        after a move that failed in execution would recall that move while its cube still stands at its
        start (traced on cube-quadruple task 1 seed 0: an episode-wide cache recalled one failing move in
        the searches after it, 9 searches against 3 without the cache)."""
        cache = PlanCache() if self.plan_cache else None
        if self.workspace is not None:
            return MoveObjective(self, spec, self.workspace, cache)
        return CubeObjective(self, spec, cache)


def data_speed(states: np.ndarray, world: CubeWorld) -> float:
    """The top per-step, per-axis displacement of the effector and the cubes in planned-state episodes
    [E, L, D] (the 99.9th percentile: a few contact jolts are not the arm's speed)."""
    pos = np.concatenate([states[..., :3]] + [states[..., world.cube_dims(i)] for i in range(world.cubes)], axis=-1)
    return float(np.percentile(np.abs(np.diff(pos, axis=1)), 99.9))




def placed(cubes: np.ndarray, goal: np.ndarray, tolerance: float) -> np.ndarray:
    """[B, T, n]: whether each cube of plans [B, T, n, 3] is at its goal [n, 3] at each step, counting a cube
    only if it was there at the plan's start or has been lifted by `LIFT` since (`CubeObjective`)."""
    at_goal = np.linalg.norm(cubes - goal, axis=-1) <= tolerance
    return at_goal & (at_goal[:, :1] | lifted(cubes[..., 2]))


class CubeObjective:
    """The goal: every cube at its position in `spec.target` (3 numbers per cube). Candidates move one
    unsolved cube each; a plan is valid when it passes the five cube tests and never warps; it arrives
    when all cubes are within `spec.tolerance` of their goals, each one either there from the plan's
    start or lifted on its way (`placed`: no slide counts as a move); progress is the cubes' summed distance to
    their goals plus the effector's distance to the nearest cube still away from its goal. With a `cache`, successful one-cube moves are stored and reused (`cmctd.cube.plan_cache`)."""

    bounded = True

    def __init__(self, knowledge: CubeKnowledge, spec, cache: PlanCache | None = None):
        self.knowledge = knowledge
        self.cache = cache
        self.world = knowledge.world
        self.spec = spec
        self.dim = self.world.state_dim
        self.goal = np.asarray(spec.target, dtype=np.float64).reshape(self.world.cubes, 3)
        self.tolerance = spec.tolerance

    def cubes_of(self, states: np.ndarray) -> np.ndarray:
        """[..., cubes, 3] cube positions of planned states [..., D]."""
        return self.world.state_cubes(states)

    def unsolved(self, state: np.ndarray) -> list[int]:
        far = np.linalg.norm(self.cubes_of(state) - self.goal, axis=-1) > self.tolerance
        return [int(i) for i in np.flatnonzero(far)] or list(range(self.world.cubes))

    def request(self, history: np.ndarray, n: int) -> SampleRequest:
        history = np.asarray(history, dtype=np.float64).reshape(-1, self.dim)
        state = history[-1]
        cubes = self.unsolved(state)
        levels = np.asarray(self.spec.guidance, dtype=np.float64)
        which = np.resize(np.repeat(cubes, len(levels)), n)                 # cube of each row
        scales = np.resize(np.tile(levels, len(cubes)), n) * CUBE_PUSH / GUIDE_TOTAL
        targets = np.repeat(state[None], n, axis=0)
        mask = np.zeros((n, self.dim))
        for row, i in enumerate(which):
            dims = self.world.cube_dims(int(i))
            targets[row, dims] = self.goal[i]
            mask[row, dims] = 1.0
        return make_request(np.repeat(state[None], n, 0), targets, scales, "goal",
                            history=np.repeat(history[None], n, 0), has_history=np.full(n, len(history) > 1),
                            limit=None, dim=self.dim, mask=mask, hold=self.knowledge.hold_rule,
                            final_push=self.spec.final_push)

    def world_plans(self, plans: np.ndarray, request: SampleRequest) -> np.ndarray:
        return plans

    def score(self, plans: np.ndarray, request: SampleRequest) -> PlanScores:
        plans = np.asarray(plans, dtype=np.float64)
        b, t, _ = plans.shape
        cubes = self.cubes_of(plans)                                                    # [B, T, n, 3]
        dist = np.linalg.norm(cubes - self.goal, axis=-1)                               # [B, T, n]
        reached = placed(cubes, self.goal, self.tolerance).all(axis=-1)
        arrival = np.where(reached.any(axis=1), reached.argmax(axis=1), -1)
        upto = np.where(arrival >= 0, arrival, t - 1)
        bad = np.zeros((b, t), dtype=bool)
        for verdict in implausible(cubes, self.knowledge.rules, effector=plans[..., :3]).values():
            bad |= verdict
        positions = state_positions(plans)
        bad[:, 1:] |= np.abs(np.diff(positions, axis=1)).max(axis=-1) > self.knowledge.warp
        valid = ~(bad & (np.arange(t)[None] <= upto[:, None])).any(axis=1)
        reward = np.where(valid & (arrival >= 0), (t - 1 - arrival) / (t - 1), 0.0)
        total = self._remaining(plans[..., :3], cubes, dist)
        return PlanScores(reward, valid, arrival, total[:, -1], total.min(axis=1))

    def _remaining(self, effector: np.ndarray, cubes: np.ndarray, dist: np.ndarray) -> np.ndarray:
        """[...]: what is left to do: the cubes' summed distance to their goals, plus the effector's
        distance to the nearest cube not at its goal (a cube moves only in the gripper: the arm's way to
        the next cube is progress too); effector [..., 3], cubes [..., n, 3], dist [..., n]."""
        reach = np.linalg.norm(cubes - effector[..., None, :], axis=-1)
        open_ = dist > self.tolerance
        nearest = np.where(open_, reach, np.inf).min(axis=-1)
        return dist.sum(axis=-1) + np.where(open_.any(axis=-1), nearest, 0.0)

    def positions(self, states: np.ndarray) -> np.ndarray:
        return state_positions(states)

    def distance(self, states: np.ndarray) -> np.ndarray:
        states = np.asarray(states, dtype=np.float64)
        cubes = self.cubes_of(states)
        return self._remaining(states[..., :3], cubes, np.linalg.norm(cubes - self.goal, axis=-1))

    def reaches(self, frames: np.ndarray) -> bool:
        cubes = self.cubes_of(np.asarray(frames).reshape(-1, self.dim))
        return bool((np.linalg.norm(cubes - self.goal, axis=-1) <= self.tolerance).all(axis=-1).any())

    def recall(self, request: SampleRequest) -> Recalled | None:
        """The request's rows whose guided cube has a stored move from this state to its goal, each
        answered by that move shifted onto the state with every other cube held where it is; the other
        rows are still sampled. None without a cache or a match."""
        if self.cache is None or request.mask is None:
            return None
        state = request.starts[0]                           # every row starts where the call was made
        found: dict[int, np.ndarray | None] = {}
        rows = []
        for mask in request.mask:
            i = self.guided_cube(mask)
            if i not in found:
                move = self.cache.find(i, state, self.goal[i])
                self.cache.hits += move is not None
                found[i] = None if move is None else self._replay(move.plan + (state - move.key), state, i)
            rows.append(found[i])
        return Recalled.of(request, rows)

    def guided_cube(self, mask: np.ndarray) -> int:
        """The cube a request row's guidance `mask` [D] pulls on."""
        return next(i for i in range(self.world.cubes) if mask[self.world.cube_dims(i)].any())

    def _replay(self, plan: np.ndarray, state: np.ndarray, cube: int) -> np.ndarray:
        """A stored move of `cube` shifted onto `state` [D], every other cube held where `state` has it."""
        for j in range(self.world.cubes):
            if j != cube:
                plan[:, self.world.cube_dims(j)] = state[self.world.cube_dims(j)]
        return plan

    def remember(self, plans: np.ndarray, request: SampleRequest, scores: PlanScores) -> None:
        """Store every valid candidate whose guided cube ends placed at its goal (lifted on its way)."""
        if self.cache is None or request.mask is None:
            return
        done = placed(self.cubes_of(np.asarray(plans, dtype=np.float64)), self.goal, self.tolerance)[:, -1]
        for row in np.flatnonzero(scores.valid):
            i = self.guided_cube(request.mask[row])
            if done[row, i]:
                self.cache.add(i, plans[row], self.goal[i])

    def stats(self) -> dict:
        return self.cache.stats() if self.cache is not None else {}
