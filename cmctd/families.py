"""The world families, and the one place a world name is turned into its family: a new family is one
sub-package with a `FAMILY` record (`cmctd.planning.family.Family`) and one line here."""

from __future__ import annotations

from cmctd.antmaze.family import FAMILY as ANTMAZE
from cmctd.cube.family import FAMILY as CUBE
from cmctd.errors import UserError
from cmctd.planning.family import Family
from cmctd.pointmaze.family import FAMILY as POINTMAZE
from cmctd.visual.family import FAMILY as VISUAL

FAMILIES: tuple[Family, ...] = (
    POINTMAZE,
    CUBE,
    VISUAL,
    ANTMAZE,
)


def world_names() -> tuple[str, ...]:
    """Every family's worlds, by their short names."""
    return tuple(w for f in FAMILIES for w in f.worlds())


def resolve_world(name: str) -> tuple[Family, str]:
    """The family of world `name` (a short name or one of OGBench's dataset names) and its short name;
    an unknown name is one `UserError` listing the known ones."""
    for family in FAMILIES:
        world = family.resolve(name.strip())
        if world is not None:
            return family, world
    raise UserError(f"unknown world {name.strip()!r}; choose one of: {', '.join(world_names())} "
                    f"(or OGBench's dataset names, e.g. pointmaze-giant-stitch-v0)")
