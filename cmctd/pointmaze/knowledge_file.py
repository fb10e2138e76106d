"""The `data` knowledge on disk: one small .npz per maze, shipped beside the checkpoints.

Arrays only (read with `allow_pickle=False`): the free-space mask, the lattice origin and spacing (the
speed limit), and a JSON header (format, version, maze, the dataset it was estimated from, the
estimate's settings and figures, a content hash of all of it). A damaged, truncated, foreign-maze,
other-dataset or newer-version file is one `UserError`; writes are atomic, so a failed build never
replaces a good file.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np

from cmctd.artifacts import SHIPPED_CHECKPOINTS, cache_dir, find_artifact
from cmctd.errors import UserError
from cmctd.pointmaze.free_space import FreeSpace
from cmctd.pointmaze.dataset import dataset_name
from cmctd.pointmaze.knowledge import Knowledge, content_key, from_map, paper, paper_with_map
from cmctd.search.knowledge import DEFAULT_MODE, check_mode
from cmctd.pointmaze import occupancy
from cmctd.pointmaze.occupancy import PLAN_TOLERANCE, OccupancyEstimate, free_space

FORMAT = "cmctd-knowledge"
VERSION = 1
SHIPPED_DIR = SHIPPED_CHECKPOINTS


def fingerprint(values: np.ndarray, stride: int = 1) -> str:
    """A short hash of every `stride`-th row of `values`: which dataset a knowledge file was estimated
    from (PointMaze: all float32 observations; visual worlds: every 97th uint8 frame)."""
    import hashlib

    return hashlib.sha256(np.ascontiguousarray(values[::stride]).tobytes()).hexdigest()[:16]


def shipped_path(maze: str) -> Path:
    return SHIPPED_DIR / f"{maze}-knowledge.npz"


def default_path(maze: str) -> Path:
    """Where `cmctd-cluster knowledge` writes by default, and the first place planners look."""
    return cache_dir() / "knowledge" / f"{maze}-knowledge.npz"


def find(maze: str, path: Path | None = None) -> Path:
    """The knowledge file planners use: `path`, else the user's built one, else the shipped one."""
    return find_artifact(path, default_path(maze), shipped_path(maze),
                         f"no knowledge file for {maze}; build it with `cmctd-cluster knowledge --maze {maze}`")


def _key(maze: str, dataset: str, free: FreeSpace) -> str:
    return content_key(FORMAT, VERSION, maze, dataset, free.origin.astype(np.float64), float(free.step),
                       free.mask.astype(np.uint8))


def write(path: Path, maze: str, dataset: str, fingerprint: str, est: OccupancyEstimate, settings: dict) -> str:
    """Write the estimate `est` of `dataset` (its name) for `maze` to `path` atomically; returns the key."""
    free = est.free
    key = _key(maze, dataset, free)
    header = {"format": FORMAT, "version": VERSION, "maze": maze, "dataset": dataset,
              "dataset_sha256": fingerprint, "episodes": est.episodes, "transitions": est.transitions,
              "visited_points": est.visited_points, "free_points": est.free_points, "speed": est.speed,
              "settings": settings, "key": key}
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(tmp, header=np.array(json.dumps(header, sort_keys=True)),
                            mask=np.packbits(free.mask, axis=None), shape=np.array(free.shape, dtype=np.int64),
                            origin=free.origin.astype(np.float64), step=np.array(float(free.step)))
        os.replace(tmp, path)
    except OSError as e:
        raise UserError(f"cannot write knowledge file {path}: {e.strerror or e}") from None
    return key


def estimate_to_file(path: Path, maze: str, dataset: str, episodes: np.ndarray, fingerprint: str) -> dict:
    """Estimate free space and speed from the positions of `dataset`'s episodes [E, L, 2] (its name, its
    `fingerprint`), write them to `path` as `maze`'s data knowledge, and return what was written."""
    est = occupancy.estimate(episodes)
    settings = {"speed_quantile": occupancy.SPEED_QUANTILE, "close_radius": occupancy.CLOSE_RADIUS,
                "min_connected": occupancy.MIN_CONNECTED}
    key = write(path, maze, dataset, fingerprint, est, settings)
    return {"maze": maze, "file": str(path), "key": key, "dataset": dataset, "episodes": est.episodes,
            "speed": round(est.speed, 6), "visited_points": est.visited_points, "free_points": est.free_points,
            "bytes": Path(path).stat().st_size}


def read_header(path: Path) -> dict:
    """The JSON header of a knowledge file (checked as `read` checks it)."""
    return _read(Path(path))[0]


def read(path: Path, maze: str, dataset: str | None = None) -> Knowledge:
    """The `data` knowledge in `path` for `maze` (a maze, or a visual world: `dataset` names the dataset
    it must come from; default the maze's stitch dataset)."""
    path = Path(path)
    header, free = _read(path)
    if header["maze"] != maze:
        raise UserError(f"knowledge file {path} is for maze {header['maze']!r}, not {maze!r}")
    dataset = dataset or dataset_name(maze)
    if not str(header["dataset"]).startswith(dataset):
        raise UserError(f"knowledge file {path} was estimated from dataset {header['dataset']!r}, not from a "
                        f"{dataset} dataset; rebuild it with `cmctd-cluster knowledge --maze {maze}`")
    return Knowledge(maze, "data", float(free.step), free, key=content_key(header["key"], PLAN_TOLERANCE),
                     source=f"{path.name}: estimated from {header['dataset']} ({header['episodes']} episodes)")


def _read(path: Path) -> tuple[dict, FreeSpace]:
    what = f"knowledge file {path}"
    if not path.is_file():
        raise UserError(f"{what} does not exist; build it with `cmctd-cluster knowledge --maze MAZE`")
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(str(z["header"][()]))
            shape = tuple(int(v) for v in z["shape"])
            bits = z["mask"]
            origin = np.asarray(z["origin"], dtype=np.float64)
            step = float(z["step"][()])
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, json.JSONDecodeError) as e:
        raise UserError(f"cannot read {what} ({type(e).__name__}); it is damaged or not a cmctd knowledge "
                        f"file") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise UserError(f"{what} is not a cmctd knowledge file")
    if not isinstance(header.get("version"), int) or header["version"] > VERSION:
        raise UserError(f"{what} has format version {header.get('version')!r}; this cmctd reads version "
                        f"{VERSION} and older (upgrade cmctd, or rebuild the file)")
    try:
        mask = np.unpackbits(bits, count=int(np.prod(shape))).astype(bool).reshape(shape)
    except ValueError:
        raise UserError(f"{what} is damaged (its mask does not fit its shape)") from None
    if origin.shape != (2,) or not step > 0 or len(shape) != 2:
        raise UserError(f"{what} is damaged (bad lattice)")
    free = free_space(origin, step, mask)
    if _key(header.get("maze"), header.get("dataset"), free) != header.get("key"):
        raise UserError(f"{what} fails its content hash; it is damaged (rebuild it with "
                        f"`cmctd-cluster knowledge --maze {header.get('maze', 'MAZE')}`)")
    return header, free


def load_knowledge(world, mode: str = DEFAULT_MODE, path=None, dataset: str | None = None) -> Knowledge:
    """The knowledge of `mode` for `world`: the data estimate from `path` (default: the shipped file;
    `dataset`: the dataset it must come from, as `read`), the paper's agent, or the env map (privileged;
    with the paper's agent, `paper-map`)."""
    if check_mode(mode) == "map":
        return from_map(world)
    data = read(find(world.name, path), world.name, dataset)
    if mode == "paper-map":
        return paper_with_map(data, world.geometry)
    return data if mode == "data" else paper(data)
