"""Where a planner's files are found: the file a user named, else the one they built under
`$CMCTD_HOME`, else the one shipped with the package (knowledge files, plan graphs)."""

from __future__ import annotations

import os
import tempfile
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


def output_folder(folder: Path) -> Path:
    """Create `folder` and prove a file can be written there, before any work starts."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".write-test-"):
            pass
    except OSError as e:
        raise UserError(f"cannot write to {folder}: {e.strerror or e}; choose another --out") from None
    return folder


def output_file(path: Path) -> Path:
    """`output_folder` for the folder a file is written into."""
    output_folder(Path(path).parent)
    return Path(path)


#: The packages whose versions change a result (the simulator's physics above all: `pyproject.toml`).
RESULT_PACKAGES = ("mujoco", "ogbench", "torch", "numpy", "ray")


def versions() -> dict[str, str]:
    """The installed versions of `RESULT_PACKAGES`, written beside every result."""
    from importlib.metadata import PackageNotFoundError, version
    found = {}
    for name in RESULT_PACKAGES:
        try:
            found[name] = version(name)
        except PackageNotFoundError:
            found[name] = "not installed"
    return found
