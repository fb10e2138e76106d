"""The Online Composer's search tree (paper §3.1, appendix D): a Monte Carlo tree over whole plans.

Every node holds one diffusion plan (its *segment*) stitched onto its parent's end: the parent's tail is
the history the new plan is conditioned on, so a node's full plan is the concatenation of the segments
on its root path. One iteration selects a node by UCT, fills its child slots with best-of-N plans sampled
over the guidance set, estimates the child by *fast replanning* (jumpy plans, one after another, toward the
target until the full-plan horizon or no progress) and backs the reward up (max, as MCTD does).

The tree knows nothing of where the denoiser runs (`Sampler`) nor what the target means: `SearchSpec`
names the target, the guidance kind and the limits, so the same tree serves the task goal (Online and
Distributed Composer), a waypoint (Preplan graph edges) and any origin; the world's knowledge turns
the spec into an `Objective` (`cmctd.search.objective`: candidate requests, scores, progress), so the same
tree serves every world.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from cmctd.search.knowledge import WorldKnowledge
from cmctd.search.knowledge import GOAL_TOLERANCE
from cmctd.search.novelty import UCT_C as NOVELTY_UCT_C, novel_length, novelty_value
from cmctd.diffusion.request import DEFAULT_JUMP, DEFAULT_STEPS
from cmctd.diffusion.sampler import SampleCall, Sampler

UCT_C = math.sqrt(2.0)
#: How a search measures nearness to its target (`SearchSpec.progress`).
PROGRESS = ("free", "straight", "novelty")
#: Extra expansion attempts a node gets when its best-of-N batch held no plausible plan.
RETRIES = 2


@dataclass(frozen=True)
class SearchSpec:
    """What one tree searches for and within which limits.

    target: world xy the plans are guided to; kind: 'goal' (J = -sum of distances) or 'position'
    (J = -min distance). budget: expansions; max_concat: plans per root path; full_horizon: steps of
    the whole plan (L); samples: best-of-N candidates per expansion, spread over `guidance`;
    children: children per node; fast_replanning: estimate children by jumpy rollouts (False: by the
    child's own plan only); sim_samples: candidates per rollout plan; min_progress: a rollout stops when
    a plan brings it less than this much closer to the target. adopt_rollouts: when a rollout arrives,
    its plans (valid model plans, each conditioned on the one before) join the tree as a chain of
    nodes, so the search ends with that plan (our addition; the paper only scores rollouts).
    random_ties: an expansion whose candidates all miss the target keeps a random valid one (the
    paper's reward ties them; this keeps siblings diverse), else the one that ends nearest;
    greedy_children: the first this many children of a node take the nearest-ending candidate even
    with random_ties (our addition: one child makes progress, the other explores; with random ties
    only, trees on large task 2 grew breadth-first and never reached the goal in 500 expansions).
    progress_reward: the most a rollout that never arrives earns for ending closer to the target than
    the root (0 is the paper's rule). progress: how "closer" is measured wherever the search compares
    plans that do not arrive (rollout progress, their reward, best-of-N for rollouts, the best node):
    'free' = distance through the free space the planner knows (`Knowledge.distance`; our addition: a
    plan that turns away from the target to go round a wall is progress; in the paper mode, which knows
    no free space, the straight line), 'straight' = straight-line distance (MCTD's), 'novelty' = the
    authors' released code's rule (`cmctd.search.novelty`): every child keeps the candidate that covers
    the most new ground (then the stronger guidance), a node whose rollout never arrives is worth the
    summed novelty of its root path, rollouts run toward the target in a straight line, and selection
    selects with its small UCT constant `cmctd.search.novelty.UCT_C`.
    uct_c: UCT's exploration constant (None: the progress rule's own, `exploration`).
    subplan: steps a node keeps of each plan it samples, the rest discarded (0: the whole plan, as the
    composers stitch; MCTD's search over one plan of `full_horizon` steps keeps subplans of
    `full_horizon / max_concat`: `cmctd.planning.registry.mctd_spec`).
    Whether plans are executed as planned, so that `full_horizon` bounds what is expanded and what
    counts as arriving, is the objective's (`Objective.bounded`); with `subplan` it always does.
    final_push: guidance also pushes on the denoiser's last level (False: that level's share is spread
    over the others, so the plan is the denoiser's own last prediction: `cmctd.diffusion.sampling.guidance_pushes`).
    """

    target: tuple[float, ...]
    guidance: tuple[float, ...]
    kind: str = "goal"
    tolerance: float = GOAL_TOLERANCE
    budget: int = 500
    max_concat: int = 10
    full_horizon: int = 1000
    samples: int = 50
    children: int = 2
    fast_replanning: bool = True
    sim_samples: int = 5
    ddim_steps: int = DEFAULT_STEPS
    jump: int = DEFAULT_JUMP
    min_progress: float = 0.5
    adopt_rollouts: bool = True
    random_ties: bool = True
    greedy_children: int = 1
    progress_reward: float = 1.0
    progress: str = "free"
    uct_c: float | None = None
    subplan: int = 0
    final_push: bool = True

    @property
    def exploration(self) -> float:
        """UCT's constant: `uct_c` where set, else the progress rule's (novelty's values are sums of
        scores of at most 0.01, so √2 would drown them: selection would be breadth-first)."""
        if self.uct_c is not None:
            return self.uct_c
        return NOVELTY_UCT_C if self.progress == "novelty" else UCT_C


@dataclass(eq=False)
class Node:
    """One plan in the tree. segment: [T, D] world frames, its first frame the parent's last; steps: env
    steps of the plan from the origin to the segment's end (the root: 0)."""

    parent: int
    segment: np.ndarray
    depth: int
    steps: int = 0
    visits: int = 0
    value: float = 0.0
    reached: bool = False
    attempts: int = 0
    recalled: bool = False
    novelty: float = 0.0
    children: list[int] = field(default_factory=list)


@dataclass(eq=False)
class _Rollout:
    """A fast-replanning rollout in progress: which child it scores, its last frames, plans so far."""

    slot: int
    index: int
    frames: np.ndarray
    dist: float
    used: int
    plans: list[np.ndarray] = field(default_factory=list)


@dataclass(frozen=True)
class SearchResult:
    """A finished (or stopped) search: the plan to the target or a failure reason, and statistics."""

    success: bool
    reason: str
    plan: np.ndarray | None
    expansions: int
    sampler_calls: int
    samples: int
    seconds: float
    nodes: int


class SearchTree:
    """A tree rooted at `origin` (optionally with a history of frames that led there); what it knows of
    the world (plan validity, progress, the speed limit its plans are projected onto) is `knowledge`,
    which makes the tree's `Objective` from the spec."""

    def __init__(self, knowledge: WorldKnowledge, origin, spec: SearchSpec, *, history=None):
        self.knowledge = knowledge
        self.spec = spec
        if spec.progress not in PROGRESS:
            raise ValueError(f"unknown progress measure {spec.progress!r}; choose one of: {', '.join(PROGRESS)}")
        self.objective = knowledge.objective(spec)
        self.distance = self.objective.distance
        dim = self.objective.dim
        origin = np.asarray(origin, dtype=np.float64).reshape(1, dim)
        root = np.asarray(history, dtype=np.float64).reshape(-1, dim) if history is not None else origin
        self.nodes: list[Node] = [Node(-1, root, 0, reached=self.objective.reaches(root))]
        self.expansions = 0
        self.sampler_calls = 0
        self.samples = 0
        self.seconds = 0.0
        self.goal_node: int | None = 0 if self.nodes[0].reached else None
        self.dead_end = False

    @property
    def bounded(self) -> bool:
        """Whether `full_horizon` bounds what is expanded and what counts as arriving: the objective's
        say, and always for MCTD's one plan (`subplan`)."""
        return self.objective.bounded or bool(self.spec.subplan)

    # ---- plans ---------------------------------------------------------------------------
    def plan(self, index: int) -> np.ndarray:
        """The full stitched plan of node `index`: root frames, then each segment without its first frame."""
        parts = []
        while index >= 0:
            node = self.nodes[index]
            parts.append(node.segment if node.parent < 0 else node.segment[1:])
            index = node.parent
        return np.concatenate(parts[::-1])

    def steps_of(self, index: int) -> int:
        """Env steps the node's plan takes from the origin (the root holds 0 steps)."""
        return self.nodes[index].steps

    def _attach(self, parent: int, segment: np.ndarray, reached: bool) -> int:
        """A new child of node `parent` holding `segment`; returns its index."""
        up = self.nodes[parent]
        self.nodes.append(Node(parent, segment, up.depth + 1, up.steps + len(segment) - 1, reached=reached))
        up.children.append(len(self.nodes) - 1)
        return len(self.nodes) - 1

    # ---- the four steps --------------------------------------------------------------------
    def expandable(self, index: int) -> bool:
        node = self.nodes[index]
        return (len(node.children) < self.spec.children and node.attempts < self.spec.children + RETRIES
                and node.depth < self.spec.max_concat and not node.reached
                and not (self.bounded and self.steps_of(index) >= self.spec.full_horizon))

    def select(self) -> int | None:
        """Descend from the root by UCT until a node with room for a child; None if nothing is left."""
        index = 0
        while not self.expandable(index):
            kids = [k for k in self.nodes[index].children if self._alive(k)]
            if not kids:
                return None
            parent_visits = max(1, self.nodes[index].visits)
            index = max(kids, key=lambda k: self.uct(k, parent_visits))
        return index

    def uct(self, index: int, parent_visits: int) -> float:
        node = self.nodes[index]
        if node.visits == 0:
            return math.inf
        return node.value + self.spec.exploration * math.sqrt(math.log(parent_visits) / node.visits)

    def _alive(self, index: int) -> bool:
        """Whether the subtree under `index` still has a node to expand (a walk: trees are small)."""
        return self.expandable(index) or any(self._alive(k) for k in self.nodes[index].children)

    def expand(self, index: int, sampler: Sampler, rng: np.random.Generator) -> list[int]:
        """Fill node `index`'s free child slots at once: one best-of-N call per slot, all sent together
        (so a server batches them, or keeps them in flight side by side), each child stitched onto the
        node's end. Returns the new children; a slot whose candidates were all implausible stays free
        (a node gets `children + RETRIES` attempts in all)."""
        spec = self.spec
        parent = self.nodes[index]
        slots = min(spec.children - len(parent.children), spec.children + RETRIES - parent.attempts,
                    max(1, spec.budget - self.expansions))
        path = self.plan(index)
        history = path[-(sampler.frame_stack + 1):]
        request = self.objective.request(history, spec.samples)
        recalled = None if parent.recalled else self.objective.recall(request)
        parent.recalled |= recalled is not None
        batches = self._sample(sampler, [request] * slots, rng, spec.ddim_steps, 1, [recalled])
        visited = self.objective.positions(path) if spec.progress == "novelty" else None
        kids = []
        for plans in batches:
            scores = self.objective.score(plans, request)
            self.objective.remember(plans, request, scores)
            if visited is not None:
                gain = novelty_value(novel_length(self.objective.positions(plans), visited))
                best = self._most_novel(scores, gain, request.scales)
            else:
                greedy = not spec.random_ties or len(parent.children) < spec.greedy_children
                best = int(np.argmax(scores.ranking_key(None if greedy else rng)))
            parent.attempts += 1
            self.expansions += 1
            if not scores.valid[best]:
                continue
            segment = scores.kept(plans, best)
            reached = bool(scores.arrival[best] >= 0)
            if spec.subplan and len(segment) - 1 > spec.subplan:
                segment = segment[: spec.subplan + 1]             # MCTD: the subplan, the rest discarded
                reached = reached and int(scores.arrival[best]) <= spec.subplan
            if reached and self.bounded and self.steps_of(index) + int(scores.arrival[best]) > spec.full_horizon:
                reached = False            # arrives after the episode's last step: a plan like any other
            if reached:
                segment = segment[: scores.arrival[best] + 1]
            kids.append(self._attach(index, segment, reached))
            if spec.progress == "novelty" and not reached:
                self.nodes[kids[-1]].novelty = parent.novelty + float(gain[best])
            if reached and self.goal_node is None:
                self.goal_node = len(self.nodes) - 1
        return kids

    @staticmethod
    def _most_novel(scores, gain: np.ndarray, scales: np.ndarray) -> int:
        """The released code's best-of-N: a valid plan first, then the reward (arrivals), then the new
        ground covered, then the stronger guidance, then the earlier row."""
        rows = np.arange(len(gain))
        return int(np.lexsort((-rows, np.asarray(scales), gain, scores.reward, scores.valid))[-1])

    def simulate(self, kids: list[int], sampler: Sampler, rng: np.random.Generator) -> list[float]:
        """Rewards of nodes `kids`: each plan completed by fast replanning (the rollouts advance in
        lockstep, one call per rollout per step, sent together), scored over the full horizon."""
        spec = self.spec
        rewards: list[float] = [0.0] * len(kids)
        active = []
        for slot, index in enumerate(kids):
            node = self.nodes[index]
            used = self.steps_of(index)
            if node.reached:
                rewards[slot] = (spec.full_horizon - used) / spec.full_horizon
            elif not spec.fast_replanning or used >= spec.full_horizon:
                rewards[slot] = self._miss_reward(index, node.segment[-1])
            else:
                frames = self.plan(index)[-(sampler.frame_stack + 1):]
                active.append(_Rollout(slot, index, frames, float(self.distance(frames[-1])), used))
        while active:
            requests = [self.objective.request(r.frames, spec.sim_samples) for r in active]
            batches = self._sample(sampler, requests, rng, spec.ddim_steps, spec.jump,
                                   [self.objective.recall(q) for q in requests])
            still = []
            for r, request, plans in zip(active, requests, batches):
                scores = self.objective.score(plans, request)
                self.objective.remember(plans, request, scores)
                best = int(np.argmax(scores.ranking_key()))
                if not scores.valid[best]:
                    rewards[r.slot] = self._miss_reward(r.index, r.frames[-1])
                    continue
                if scores.arrival[best] >= 0:
                    used = r.used + int(scores.arrival[best])
                    depth = self.nodes[r.index].depth + len(r.plans) + 1
                    # (MCTD's one plan ends at its horizon; the composers' trees adopt as they always did)
                    if spec.adopt_rollouts and depth <= spec.max_concat and (used <= spec.full_horizon or not spec.subplan):
                        self._adopt(r.index, r.plans + [plans[best][: scores.arrival[best] + 1]])
                    rewards[r.slot] = max(0.0, (spec.full_horizon - used) / spec.full_horizon)
                    continue
                kept = scores.kept(plans, best)
                r.plans.append(kept)
                r.used += sampler.horizon if scores.end is None else len(kept) - 1
                new_dist = float(scores.final_distance[best])
                progressed = r.dist - new_dist >= spec.min_progress
                r.dist = new_dist
                r.frames = kept[-(sampler.frame_stack + 1):]
                if progressed and r.used < spec.full_horizon:
                    still.append(r)
                else:
                    rewards[r.slot] = self._miss_reward(r.index, r.frames[-1])
            active = still
        return rewards

    def _adopt(self, index: int, segments: list[np.ndarray]) -> None:
        """Hang an arriving rollout's plans under node `index` as a chain; its last node reaches."""
        for k, segment in enumerate(segments):
            index = self._attach(index, segment, reached=k == len(segments) - 1)
        if self.goal_node is None:
            self.goal_node = index

    def _miss_reward(self, index: int, xy: np.ndarray) -> float:
        """The reward of node `index` whose rollout ended at `xy` without arriving: its path's novelty
        ('novelty' progress), else `_progress_reward`."""
        return self.nodes[index].novelty if self.spec.progress == "novelty" else self._progress_reward(xy)

    def _progress_reward(self, xy: np.ndarray) -> float:
        """For a rollout that never arrives: up to `progress_reward` for having come closer to the target
        than the root (our addition; MCTD gives 0), so the search still prefers progress."""
        d0 = float(self.distance(self.nodes[0].segment[-1]))
        d = float(self.distance(xy))
        return self.spec.progress_reward * max(0.0, 1.0 - d / d0) if 0 < d0 < math.inf else 0.0

    def backpropagate(self, index: int, reward: float) -> None:
        """Visits +1 and value = max(value, reward) from `index` up to the root."""
        while index >= 0:
            node = self.nodes[index]
            node.visits += 1
            node.value = max(node.value, reward)
            index = node.parent

    def _sample(self, sampler: Sampler, requests: list, rng: np.random.Generator, steps: int,
                jump: int, recalled: list | None = None) -> list[np.ndarray]:
        """Candidates [B, T, D] per request: sampled, with the rows the objective recalled
        (`recalled[i]`, a `Recalled`) taken from memory and only the rest sampled. Every request draws
        its seed, so the rng stream is the same whatever the cache holds."""
        calls = [SampleCall(r, int(rng.integers(2**63 - 1)), steps, jump) for r in requests]
        recalled = list(recalled or []) + [None] * (len(calls) - len(recalled or []))
        todo = [c if p is None else SampleCall(p.rest, c.seed, steps, jump)
                for c, p in zip(calls, recalled) if p is None or p.rest is not None]
        self.sampler_calls += len(todo)
        self.samples += sum(len(c.request) for c in todo)
        sampled = iter([self.objective.world_plans(p, c.request)
                        for c, p in zip(todo, sampler.sample_many(todo) if todo else [])])
        return [next(sampled) if p is None else p.merge(next(sampled) if p.rest is not None else None)
                for p in recalled]

    # ---- driving ---------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.goal_node is not None or self.expansions >= self.spec.budget or self.dead_end

    def iterate(self, sampler: Sampler, rng: np.random.Generator) -> list[int]:
        """One select-expand-simulate-backpropagate round; returns the new children (none: no plausible
        plan, or the tree is exhausted, which sets `dead_end`)."""
        t0 = time.perf_counter()
        index = self.select()
        if index is None:
            self.dead_end = True
            return []
        kids = self.expand(index, sampler, rng)
        if not kids:
            self.backpropagate(index, 0.0)
        for kid, reward in zip(kids, self.simulate(kids, sampler, rng)):
            self.backpropagate(kid, reward)
        self.seconds += time.perf_counter() - t0
        return kids

    def grow(self, sampler: Sampler, rng: np.random.Generator, iterations: int | None = None,
             should_stop=lambda: False) -> None:
        """Iterate until done, `iterations` rounds have run, or `should_stop()` says so."""
        k = 0
        while not self.done and (iterations is None or k < iterations) and not should_stop():
            self.iterate(sampler, rng)
            k += 1

    def best_node(self) -> int:
        """The node whose plan ends closest to the target (the goal node when there is one)."""
        if self.goal_node is not None:
            return self.goal_node
        return min(range(len(self.nodes)), key=lambda i: float(self.distance(self.nodes[i].segment[-1])))

    def result(self) -> SearchResult:
        if self.goal_node is not None:
            success, reason, plan = True, "reached", self.plan(self.goal_node)
        else:
            reason = "no progress" if self.dead_end else "budget"
            success, plan = False, None
        return SearchResult(success, reason, plan, self.expansions, self.sampler_calls, self.samples,
                            self.seconds, len(self.nodes))

    def plans(self) -> list[np.ndarray]:
        """Every node's segment (for pictures of the tree)."""
        return [n.segment for n in self.nodes[1:]]
