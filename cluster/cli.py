"""`cmctd-cluster`: builds the sub-commands and dispatches; each command lives in `cluster.commands`."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from cluster.commands import build_graph, dataset, evaluate, knowledge, plan, train, waypoints
from cmctd.errors import UserError

COMMANDS = (plan, build_graph, dataset, knowledge, train, evaluate, waypoints)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cmctd-cluster",
        description="Compositional Monte Carlo Tree Diffusion on OGBench PointMaze.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def _terminate(signum, frame):
    """SIGTERM ends a command like Ctrl-C: finished results are kept and an embedded Ray is shut down."""
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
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
