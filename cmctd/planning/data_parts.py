"""Offline datasets made in parallel processes, resumable: the part-file machinery every world's
generator shares (cube play data, visual maze data).

A dataset is cut into chunks of episodes; each is made by a process (`make_chunk(name, seed, split,
first, count)`, a module-level function so a spawned process can run it) and saved as a part file as
soon as it is done, so an interrupted generation resumes where it stopped. Every episode is seeded from
(seed, split, index) alone (`episode_seed`), so a dataset is the same whatever the number of processes.
"""

from __future__ import annotations

import os
import shutil
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Callable

import numpy as np

from cmctd.artifacts import val_path
from cmctd.planning.dataset_file import FIELDS, load_dataset, save_dataset
from cmctd.planning.family import DatasetRequest

SPLITS = {"train": 0, "val": 1}

#: Per-episode records beside OGBench's fields that a chunk may hold (the goal cell of a stitch episode).
EXTRA = ("cmctd_goal_ij",)

ChunkMaker = Callable[[str, int, str, int, int], dict]


def episode_seed(seed: int, split: str, index: int) -> int:
    """The seed of one episode (its env reset and its generator's draws)."""
    return int(np.random.SeedSequence([seed, SPLITS[split], index]).generate_state(1)[0])


def _part_path(parts: Path, split: str, first: int, count: int) -> Path:
    return parts / f"{split}-{first:07d}-{count}.npz"


def _make_part(make_chunk: ChunkMaker, name: str, seed: int, split: str, first: int, count: int, path: str) -> int:
    """A process's unit of work: one chunk of episodes, written to its part file."""
    save_dataset(Path(path), make_chunk(name, seed, split, first, count), name)
    return count


def generate_parts(name: str, make_chunk: ChunkMaker, train: Path, episodes: int, val_episodes: int, seed: int,
                   workers: int, chunk: int, progress: Callable[[int], None] | None = None) -> None:
    """Write `train` and its `-val.npz` (`episodes` and `val_episodes` episodes, `chunk` per part) for
    world `name` with `workers` processes, reusing finished part files of an earlier interrupted run
    with the same settings."""
    train = Path(train)
    parts = train.with_name(f".{train.stem}-seed{seed}-parts")
    parts.mkdir(parents=True, exist_ok=True)
    plan = {split: [(first, min(chunk, n - first)) for first in range(0, n, chunk)]
            for split, n in (("train", episodes), ("val", val_episodes))}
    todo = [(split, first, count) for split, chunks in plan.items() for first, count in chunks
            if not _part_path(parts, split, first, count).is_file()]
    done = sum(count for chunks in plan.values() for _, count in chunks) - sum(c for _, _, c in todo)
    if progress:
        progress(done)
    if todo:
        pool = ProcessPoolExecutor(max_workers=max(1, workers), mp_context=_spawn())
        try:
            futures = [pool.submit(_make_part, make_chunk, name, seed, split, first, count,
                                   str(_part_path(parts, split, first, count))) for split, first, count in todo]
            for future in as_completed(futures):
                done += future.result()
                if progress:
                    progress(done)
        except BaseException:
            # Ctrl-C / SIGTERM / a failed chunk: stop now (waiting would finish every queued chunk);
            # finished part files stay for the next run, an unfinished one was never renamed into place
            for process in list(getattr(pool, "_processes", {}).values()):
                process.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown()
    for split, path in (("train", train), ("val", val_path(train))):
        chunks = [load_dataset(_part_path(parts, split, first, count), name, extra=EXTRA)
                  for first, count in plan[split]]
        keys = [k for k in FIELDS + EXTRA if all(k in c for c in chunks)]
        save_dataset(path, {k: np.concatenate([c[k] for c in chunks]) for k in keys}, name)
    shutil.rmtree(parts)


def _spawn():
    import multiprocessing

    return multiprocessing.get_context("spawn")


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)))


def part_sizes(request: DatasetRequest, episodes: int) -> tuple[int, int, int]:
    """(training episodes, validation episodes, processes) of a dataset made in parts: the request's,
    else `episodes`, a tenth of them (at least one) and every CPU this process may use."""
    train = request.episodes or episodes
    return train, request.val_episodes or max(1, train // 10), request.workers or default_workers()
