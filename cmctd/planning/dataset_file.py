"""An offline dataset on disk, in OGBench's npz layout (every family's): one split per file, written
atomically, read without pickle, checked for OGBench's fields and for the world it records."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

from cmctd.artifacts import cache_dir
from cmctd.errors import UserError

FIELDS = ("observations", "actions", "terminals", "qpos", "qvel")
#: The PointMaze worlds, whose files record the maze's name alone (their `--env` is pointmaze-NAME).
MAZE_NAMES = ("medium", "large", "giant")

#: The entries that record which world a file is for (the first is written; older files have the second).
WORLD_RECORDS = ("cmctd_world", "cmctd_maze")


def _make_command(world: str) -> str:
    """The command that makes `world`'s dataset (a PointMaze world is recorded by its maze's name)."""
    return f"`cmctd-cluster dataset --env {'pointmaze-' + world if world in MAZE_NAMES else world}`"


def save_dataset(path: Path, data: dict[str, np.ndarray], world: str) -> None:
    """Write one split atomically (a temp file renamed into place)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, **data, cmctd_world=np.array(world))
    os.replace(tmp, path)


def load_dataset(path: Path, world: str, extra: tuple[str, ...] = ("cmctd_goal_ij",)) -> dict[str, np.ndarray]:
    """One split, checked: readable, OGBench fields present, and recorded for world `world` (a maze or a
    cube env); `extra` entries are read too where present."""
    path = Path(path)
    make = _make_command(world)
    if not path.is_file():
        raise UserError(f"dataset file {path} does not exist; create it with {make}")
    try:
        with np.load(path, allow_pickle=False) as f:
            missing = [k for k in FIELDS if k not in f.files]
            if missing:
                raise UserError(f"dataset file {path} lacks {', '.join(missing)}; it is not an OGBench dataset")
            data = {k: f[k] for k in FIELDS + tuple(extra) if k in f.files}
            records = [str(f[k]) for k in WORLD_RECORDS if k in f.files]
    except UserError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise UserError(f"cannot read dataset file {path} ({type(e).__name__}); regenerate it with {make}") from None
    if records and records[0] != world:
        raise UserError(f"dataset file {path} is for {records[0]!r}, not {world!r}")
    return data


def default_path(dataset_name: str) -> Path:
    """Where a generated dataset of OGBench's name `dataset_name` lives: `$CMCTD_HOME/datasets/NAME.npz`."""
    return cache_dir() / "datasets" / f"{dataset_name}.npz"
