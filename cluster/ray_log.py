"""Ray's own messages out of the user's way: a log file instead of the terminal.

Ray writes to the process's file descriptor 2 from places Python cannot silence (the C++ core worker's
error lines, the logging handlers Ray installed on the original `sys.stderr`), and its driver prints
the raylet's "N PYTHON worker processes have been started" warnings to `sys.stdout` from a thread of
its own (`ray._private.worker.print_to_stdstream`; `cmctd.cluster.connection.route_driver_prints` sends those to descriptor 2
instead). `ray_messages` points descriptor 2 at a log file for the duration of a command, and moves
Python's own `sys.stderr` (our `error:` lines, progress bars) to a copy of the real terminal, so the
user sees the summary, the progress bars and errors, and Ray's chatter lands in the file (named at the
end when it holds anything). The embedded Ray a command started is shut down inside, so its exit
messages land there too.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from pathlib import Path
from typing import Iterator

from cmctd.artifacts import cache_dir
from cmctd.cluster.connection import disconnect


def log_path(command: str) -> Path:
    return cache_dir() / "logs" / f"{command}-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.log"


@contextlib.contextmanager
def ray_messages(path: Path, verbose: bool = False) -> Iterator[Path | None]:
    """Descriptor 2 into `path` while the block runs (unless `verbose`); yields the path (None when
    verbose or when the file cannot be made: then nothing is redirected)."""
    if verbose:
        yield None
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        log = open(path, "ab", buffering=0)
    except OSError:
        yield None
        return
    sys.stderr.flush()
    terminal = os.dup(2)
    python_stderr = sys.stderr
    uses_fd2 = _fileno(python_stderr) == 2
    if uses_fd2:    # (under pytest's capsys sys.stderr is not descriptor 2: leave it alone)
        sys.stderr = os.fdopen(os.dup(terminal), "w", buffering=1, encoding=python_stderr.encoding,
                               errors="backslashreplace")
    os.dup2(log.fileno(), 2)
    try:
        yield path
    finally:
        disconnect()                       # the embedded Ray's exit messages land in the log too
        sys.stderr.flush()
        os.dup2(terminal, 2)
        os.close(terminal)
        if uses_fd2:
            sys.stderr.close()
            sys.stderr = python_stderr
        log.close()
        if path.stat().st_size == 0:
            path.unlink()


def _fileno(stream) -> int | None:
    try:
        return stream.fileno()
    except (AttributeError, OSError, ValueError):
        return None
