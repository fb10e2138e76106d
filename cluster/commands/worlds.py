"""The CLI's one world dispatch: `--env NAME` (comma lists where a command takes several; OGBench's
dataset names or short forms) turned into families and worlds, the deprecated `--maze` short form, and
the flags only one family's worlds take (`cmctd.planning.family.WorldOption`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cmctd.errors import UserError
from cmctd.families import FAMILIES, resolve_world, world_names
from cmctd.planning.family import Family


def add_world(p: argparse.ArgumentParser, many: bool = False, families: tuple[str, ...] | None = None) -> None:
    """--env (and the deprecated --maze); `families`: the only families this command serves."""
    names = [w for f in FAMILIES if families is None or f.name in families for w in f.worlds()]
    p.add_argument("--env", default=None, metavar="NAME" + ("[,NAME...]" if many else ""),
                   help=("world or comma list of worlds" if many else "world") + f": {', '.join(names)} "
                        "(or OGBench's dataset names, e.g. pointmaze-giant-stitch-v0)")
    p.add_argument("--maze", default=None, metavar="MAZE" + ("[,MAZE...]" if many else ""),
                   help="deprecated short form of --env pointmaze-MAZE (medium, large, giant), kept for this release")
    p.set_defaults(world_families=families)


def add_world_options(p: argparse.ArgumentParser, command: str) -> None:
    """Every family's own flags that `command` offers."""
    for family in FAMILIES:
        offered = [o for o in family.options if command in o.commands]
        group = p.add_argument_group(f"{family.name} worlds only") if offered else None
        for o in offered:
            if o.path:
                group.add_argument(o.flag, dest=o.dest, type=Path, default=None, help=o.help)
            elif o.word:
                group.add_argument(o.flag, dest=o.dest, default=None, metavar=o.word, help=o.help)
            else:
                group.add_argument(o.flag, dest=o.dest, action="store_true", help=o.help)


def worlds_from_args(args: argparse.Namespace, many: bool = False) -> list[tuple[Family, str]]:
    """The (family, world) pairs --env or --maze names; exactly one of them, one world unless `many`."""
    if (args.env is None) == (args.maze is None):
        raise UserError(f"name {'the worlds' if many else 'one world'}: --env NAME ({', '.join(world_names())})")
    names = args.env.split(",") if args.env is not None else [f"pointmaze-{m.strip()}" for m in args.maze.split(",")]
    worlds = [resolve_world(n) for n in names]
    if not many and len(worlds) > 1:
        raise UserError(f"name one world, not {len(worlds)}")
    served = getattr(args, "world_families", None)
    for family, world in worlds:
        if served is not None and family.name not in served:
            raise UserError(f"{world} is a {family.name} world; this command is for "
                            f"{', '.join(f.name for f in FAMILIES if f.name in served)} worlds")
    return worlds


def world_options(args: argparse.Namespace, family: Family, named: list[Family] | None = None) -> dict[str, Any]:
    """The values of `family`'s own flags; a flag of a family none of the `named` worlds belongs to
    (default: `family` alone) is one `UserError`."""
    named_names = {f.name for f in (named or [family])}
    for other in FAMILIES:
        if other.name in named_names:
            continue
        for o in other.options:
            if getattr(args, o.dest, None) not in (None, False):
                raise UserError(f"{o.flag} is for {other.name} worlds ({', '.join(other.worlds())})")
    return {o.dest: getattr(args, o.dest, None) for o in family.options}
