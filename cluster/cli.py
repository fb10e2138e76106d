"""`cmctd-cluster`: builds the sub-commands and dispatches; each command lives in `cmctd.cluster.commands`."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from cmctd.cluster.commands import (build_graph, controller, dataset, datastitch, evaluate, knowledge, plan, train,
                                    vision, waypoints)
from cmctd.cluster.commands.options import OneLineParser
from cmctd.cluster.ray_log import log_path, ray_messages
from cmctd.errors import UserError

COMMANDS = (plan, build_graph, dataset, datastitch, knowledge, train, controller, vision, evaluate, waypoints)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="cmctd-cluster",
        description="Compositional Monte Carlo Tree Diffusion on OGBench PointMaze, cube manipulation and Visual PointMaze.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        command.add_parser(sub)
    for p in sub.choices.values():
        p.add_argument("--verbose", action="store_true",
                       help="show Ray's own messages (default: into a log file named at the end)")
    return parser


def _terminate(signum, frame):
    """SIGTERM ends a command like Ctrl-C: finished results are kept and an embedded Ray is shut down."""
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:                 # --help (0) or one `error:` line (2)
        return int(e.code or 0)
    args.argv = ["cmctd-cluster", *(sys.argv[1:] if argv is None else argv)]   # results record their command
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
    with ray_messages(log_path(args.command), args.verbose) as log:
        code = _run(args)
    if log is not None and log.exists() and code in (0, 1):
        print(f"Ray's own messages are in {log} (--verbose shows them)")
    return code


def _run(args: argparse.Namespace) -> int:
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
