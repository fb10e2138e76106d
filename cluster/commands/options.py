"""Argument types shared by several sub-commands."""

from __future__ import annotations

import argparse
import re

from cmctd.worlds import MAZES


def int_list(text: str) -> list[int]:
    """'1-5' -> [1..5]; '0,2,4' -> [0, 2, 4]; '3' -> [3]; ranges and commas mix."""
    values: list[int] = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m or (m.group(2) is not None and int(m.group(2)) < int(m.group(1))):
            raise argparse.ArgumentTypeError(f"{text!r} is not a list like 1-5 or 0,2,4")
        lo = int(m.group(1))
        values.extend(range(lo, int(m.group(2) or lo) + 1))
    return values


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return value


def add_maze(parser: argparse.ArgumentParser, required: bool = True) -> None:
    # Not `choices=`: an unknown maze must be one `error:` line with exit 2 from our own check.
    parser.add_argument("--maze", required=required, metavar="{" + ",".join(MAZES) + "}",
                        help="PointMaze world")


def add_query(parser: argparse.ArgumentParser, many: bool) -> None:
    """--tasks/--task, or an arbitrary pair with --start-cell/--goal-cell (row,column)."""
    if many:
        parser.add_argument("--tasks", type=int_list, default=None,
                            help="evaluation tasks, e.g. 1-5 (default: all five)")
    else:
        parser.add_argument("--task", type=int, default=None, help="evaluation task 1-5")
    parser.add_argument("--start-cell", metavar="I,J", help="custom start cell (row,column)")
    parser.add_argument("--goal-cell", metavar="I,J", help="custom goal cell (row,column)")
