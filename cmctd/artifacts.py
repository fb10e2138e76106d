"""Where a planner's files are found: the file a user named, else the one they built under
`$CMCTD_HOME`, else the one shipped with the package (knowledge files, plan graphs)."""

from __future__ import annotations

from pathlib import Path

from cmctd.errors import UserError


def find_artifact(named: Path | str | None, built: Path, shipped: Path, missing: str) -> Path:
    """`named` if given (checked when read), else the first of `built`, `shipped` that exists; with
    none, a `UserError` saying `missing` (what to run)."""
    if named is not None:
        return Path(named)
    for candidate in (built, shipped):
        if candidate.is_file():
            return candidate
    raise UserError(missing)
