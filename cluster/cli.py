"""`cmctd-cluster`: builds the sub-commands and dispatches; each command lives in `cluster.commands`."""

from __future__ import annotations

import argparse
import sys

from cluster.commands import dataset, evaluate, plan, train, waypoints
from cmctd.errors import UserError

COMMANDS = (plan, dataset, train, evaluate, waypoints)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cmctd-cluster",
        description="Compositional Monte Carlo Tree Diffusion on OGBench PointMaze.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except UserError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into e.g. `head`
        return 0
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
