"""DataStitch, the paper's data-side baseline (its appendix B, after HMD and DiffStitch): the stitch
dataset's trajectories lengthened five-fold by stitching its own episodes together with synthetic
bridges, so that a planner trained on them plans a whole task in one horizon.

A long trajectory begins as one stitch episode. Four times, the planner trained on the same data
samples `CANDIDATES` bridges (over its guidance set) from the trajectory's end toward the start of
another episode that begins `REACH` away (distances between data points: no map), keeps the shortest
that arrives within one step of the speed limit of that start and stays plausible under the data
knowledge (free space, speed) on the way, and appends it and then that whole episode. A trajectory whose
bridges are not all found is dropped; the rest are cut to five episodes' length. The paper's auxiliary
inverse dynamics give the bridges' actions: here a linear fit of the dataset's own (action, velocity) on
the step before and after (`InverseDynamics`); the planner never reads them, the OGBench layout holds
them. Every step records whether it is synthetic (`cmctd_bridge`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from cmctd.artifacts import val_path
from cmctd.diffusion.model import PlannerModel
from cmctd.diffusion.sampling import sample
from cmctd.errors import UserError
from cmctd.planning import dataset_file
from cmctd.pointmaze import dataset as ds
from cmctd.pointmaze.reward import score_plans

#: How many stitch episodes a lengthened trajectory holds (the paper: five times the original length).
FACTOR = 5
#: Bridge candidates sampled per join (spread over the guidance set).
CANDIDATES = 16
#: Distance (world units) from a trajectory's end within which the next episode's start is drawn.
REACH = (1.0, 4.0)
#: Draws of a next episode per join before the trajectory is dropped.
TRIES = 3
#: Rows per sampler call.
CHUNK = 2048


@dataclass(frozen=True)
class InverseDynamics:
    """A linear fit of the data's action and velocity at a step on the position steps before and after it
    (`fit`): what the paper's inverse dynamics model gives the bridges, at the size of the point's
    dynamics. Coefficients [5, 4]: (step before, step after, 1) -> (action, velocity)."""

    coefficients: np.ndarray

    @classmethod
    def fit(cls, positions: np.ndarray, actions: np.ndarray, velocities: np.ndarray) -> "InverseDynamics":
        """From episodes of positions, actions and velocities [E, T, 2] (the velocity before each step)."""
        features = cls._features(positions)
        targets = np.concatenate([actions[:, 1:-1], velocities[:, 1:-1]], axis=-1).reshape(-1, 4)
        coefficients, *_ = np.linalg.lstsq(features.reshape(-1, 5), targets, rcond=None)
        return cls(coefficients)

    @staticmethod
    def _features(positions: np.ndarray) -> np.ndarray:
        before = positions[:, 1:-1] - positions[:, :-2]
        after = positions[:, 2:] - positions[:, 1:-1]
        return np.concatenate([before, after, np.ones(before.shape[:-1] + (1,))], axis=-1)

    def __call__(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(actions, velocities) [T, 2] along positions [T, 2] (the ends repeat their neighbours')."""
        out = self._features(positions[None])[0] @ self.coefficients
        out = np.concatenate([out[:1], out, out[-1:]])
        return np.clip(out[:, :2], -1.0, 1.0), out[:, 2:]


def bridge_ends(plans: np.ndarray, targets: np.ndarray, join: float, knowledge) -> np.ndarray:
    """[B]: the first frame of each plan [B, T, 2] within `join` of its target [B, 2] with no step before
    it that `knowledge` finds implausible (the planner's own reward, `score_plans`); -1 where there is none."""
    scores = score_plans(knowledge, plans, targets, tolerance=join)
    return np.where(scores.valid, scores.arrival, -1)


def lengthen(model: PlannerModel, knowledge, episodes: np.ndarray, guidance: tuple[float, ...], seed: int,
             count: int | None = None, progress: Callable[[int], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """`count` trajectories (default: as many as keep the data's size) of `FACTOR` episodes of `episodes`
    [E, L, 2] joined by planned bridges, cut to `FACTOR * L` steps: (positions [N, FACTOR * L, 2], the
    source of each step [N, FACTOR * L]: its index in `episodes` flattened to [E * L], -1 on a bridge).
    Deterministic in `seed`; `progress(joins done)` after each of the `FACTOR - 1` rounds."""
    rng = np.random.default_rng(seed)
    e, length, _ = episodes.shape
    count = e // FACTOR if count is None else count
    first = rng.permutation(e)[:count]
    paths = [list(episodes[i]) for i in first]
    sources = [list(range(i * length, (i + 1) * length)) for i in first]
    alive = np.ones(len(first), bool)
    starts = episodes[:, 0]
    join = knowledge.speed
    history_len = model.config.frame_stack + 1

    for r in range(FACTOR - 1):
        todo = np.flatnonzero(alive)
        for _ in range(TRIES):
            if not len(todo):
                break
            ends = np.array([paths[t][-1] for t in todo])
            d = np.linalg.norm(starts[None] - ends[:, None], axis=-1)                          # [n, E]
            options = (d >= REACH[0]) & (d <= REACH[1])
            pick = np.array([rng.choice(np.flatnonzero(o)) if o.any() else -1 for o in options])
            ok = pick >= 0
            alive[todo[~ok]] = False
            todo, pick = todo[ok], pick[ok]
            if not len(todo):
                break
            rows = np.repeat(np.arange(len(todo)), CANDIDATES)
            hist = np.stack([np.array(paths[t][-history_len:]) for t in todo])[rows]
            target = starts[pick][rows]
            scales = np.resize(np.asarray(guidance, dtype=np.float64), len(rows))
            plans = np.concatenate([
                sample(model, hist[k:k + CHUNK, -1], target[k:k + CHUNK], scales[k:k + CHUNK], rng=rng,
                       history=hist[k:k + CHUNK], has_history=np.ones(len(hist[k:k + CHUNK]), bool),
                       limit=knowledge.step_limit)
                for k in range(0, len(rows), CHUNK)])
            arrival = bridge_ends(plans[..., :2], target, join, knowledge).reshape(len(todo), CANDIDATES)
            best = np.where(arrival >= 0, arrival, np.iinfo(np.int64).max).argmin(axis=1)
            found = arrival[np.arange(len(todo)), best] >= 0
            for j in np.flatnonzero(found):
                t, plan = todo[j], plans[j * CANDIDATES + best[j]]
                bridge = list(plan[1: arrival[j, best[j]] + 1, :2])
                paths[t] += bridge + list(episodes[pick[j]])
                sources[t] += [-1] * len(bridge) + list(range(pick[j] * length, (pick[j] + 1) * length))
            todo = todo[~found]
        alive[todo] = False
        if progress is not None:
            progress(r + 1)
    keep = np.flatnonzero(alive)
    out = np.stack([np.array(paths[t][: FACTOR * length]) for t in keep]) if len(keep) else np.zeros((0, FACTOR * length, 2))
    source = np.array([sources[t][: FACTOR * length] for t in keep], dtype=np.int64).reshape(len(keep), FACTOR * length)
    return out, source


def dataset_name(maze: str) -> str:
    """OGBench-style name of a maze's DataStitch dataset."""
    return f"pointmaze-{maze}-datastitch-v0"


def make_datastitch(world, model: PlannerModel, knowledge, guidance: tuple[float, ...], source: Path, out: Path,
                    seed: int = 0, count: int | None = None,
                    progress: Callable[[str, int], Callable[[int], None]] | None = None) -> str:
    """Lengthen the training and validation splits of the stitch dataset `source` (and the file beside it)
    into `out` (and the file beside it), each from its own seed (`2 seed`, `2 seed + 1`; `count`: the
    training split's trajectories, the validation split's a tenth of it); returns what was made."""
    made = []
    for split, (src, dst) in enumerate(((source, out), (val_path(source), val_path(out)))):
        data = dataset_file.load_dataset(src, world.name)
        ds.check_positions(world, data, src)
        episodes = ds.episodes_of(data)
        length = episodes.shape[1]
        if split == 0:
            dynamics = InverseDynamics.fit(episodes, data["actions"].reshape(episodes.shape),
                                           data["qvel"].reshape(episodes.shape))
        n = None if count is None else max(1, count if split == 0 else count // 10)
        bar = progress(f"{world.name} {dst.name}", FACTOR - 1) if progress is not None else None
        paths, source = lengthen(model, knowledge, episodes, guidance, 2 * seed + split, n, bar)
        if not len(paths):
            raise UserError(f"no trajectory of {src} could be lengthened (no bridge was found); is the "
                            f"planner trained on this maze's data?")
        synthetic = source < 0
        fitted = [dynamics(p) for p in paths]
        # a real step keeps its own action and velocity, a bridge's are the fitted inverse dynamics'
        actions = np.where(synthetic[..., None], np.stack([a for a, _ in fitted]), data["actions"][source])
        velocities = np.where(synthetic[..., None], np.stack([v for _, v in fitted]), data["qvel"][source])
        steps = paths.shape[1]
        terminals = np.zeros(paths.shape[:2], bool)
        terminals[:, -1] = True
        flat = {"observations": paths.reshape(-1, 2).astype(np.float32),
                "actions": actions.reshape(-1, 2).astype(np.float32),
                "terminals": terminals.reshape(-1), "qpos": paths.reshape(-1, 2).astype(np.float32),
                "qvel": velocities.reshape(-1, 2).astype(np.float32), "cmctd_bridge": synthetic.reshape(-1)}
        dataset_file.save_dataset(dst, flat, world.name)
        made.append(f"{len(paths)} trajectories of {steps} steps ({100 * synthetic.mean():.1f} % bridges, "
                    f"from {len(episodes)} episodes of {length})")
    return "; ".join(made)
