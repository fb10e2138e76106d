"""Where a planner's files are found: the file a user named, else the one they built under
`$CMCTD_HOME`, else the one shipped with the package (knowledge files, plan graphs)."""

from __future__ import annotations

import os
from pathlib import Path

from cmctd.errors import UserError

#: What ships with the package: trained checkpoints, knowledge files and waypoints; plan graphs.
SHIPPED_CHECKPOINTS = Path(__file__).resolve().parent / "checkpoints"
SHIPPED_GRAPHS = Path(__file__).resolve().parent / "graphs"


def find_artifact(named: Path | str | None, built: Path, shipped: Path, missing: str) -> Path:
    """`named` if given (checked when read), else the first of `built`, `shipped` that exists; with
    none, a `UserError` saying `missing` (what to run)."""
    if named is not None:
        return Path(named)
    for candidate in (built, shipped):
        if candidate.is_file():
            return candidate
    raise UserError(missing)


def cache_dir() -> Path:
    """Where generated data and other caches live: $CMCTD_HOME, else ~/.cache/cmctd."""
    return Path(os.environ.get("CMCTD_HOME", Path.home() / ".cache" / "cmctd")).expanduser()


def val_path(path: Path) -> Path:
    """OGBench's convention: the validation file sits beside the training file."""
    return Path(str(path).replace(".npz", "-val.npz"))
