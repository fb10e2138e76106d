"""Connecting to Ray: an embedded single-node Ray by default, or a running cluster by address.

Facts measured with Ray 2.60 that shape this: `ray.init` to an address where nothing listens hangs
for minutes, so the address is probed with a plain socket first; token authentication is on by default
and a client naming an explicit address needs `RAY_AUTH_MODE=token` (set here when the token file
exists); `address="local"` always starts a private instance, even when a `ray start` cluster runs;
`ray.init` puts its own crash handler on SIGTERM (a stack dump, then death), so the command's handler
(SIGTERM ends a command like Ctrl-C, `cmctd.cluster.cli`) is put back after it.
"""

from __future__ import annotations

import os
import signal
import socket
import sys
import threading
from pathlib import Path

from cmctd.errors import UserError

PROBE_SECONDS = 2.0
TOKEN_FILE = Path.home() / ".ray" / "auth_token"
_started_here = False     # whether `connect` called `ray.init` (and `disconnect` may end it)


def parse_address(address: str) -> tuple[str, int]:
    host, _, port = address.rpartition(":")
    if host.startswith("ray://"):
        host = host[len("ray://"):]
    if not host or not port.isdigit():
        raise UserError(f"--address {address!r} is not HOST:PORT (or 'auto')")
    return host, int(port)


def probe(address: str) -> None:
    """One clear error, in seconds, when nothing listens at `address`."""
    host, port = parse_address(address)
    try:
        with socket.create_connection((host, port), timeout=PROBE_SECONDS):
            pass
    except OSError as e:
        raise UserError(f"no Ray cluster answers at {address} ({e.strerror or type(e).__name__}); start one "
                        f"with `ray start --head --port={port}`, or leave --address out to run on an "
                        f"embedded local Ray") from None


def connect(address: str | None = None, *, num_cpus: int | None = None) -> str:
    """Initialise Ray once per process; returns a description of what it connected to."""
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address not in (None, "auto"):
        probe(address)
        if TOKEN_FILE.is_file():   # read when ray is imported, so set first
            os.environ.setdefault("RAY_AUTH_MODE", "token")
    import ray

    global _started_here
    if ray.is_initialized():
        return "Ray (already connected)"
    _started_here = True
    quiet = dict(log_to_driver=False, logging_level="ERROR")
    route_driver_prints()
    on_term = signal.getsignal(signal.SIGTERM)
    try:
        if address is None:
            ray.init(address="local", num_cpus=num_cpus or os.cpu_count(), include_dashboard=False,
                     object_store_memory=256 * 2**20, **quiet)
            return f"embedded local Ray ({int(ray.cluster_resources().get('CPU', 0))} CPUs)"
        try:
            ray.init(address=address, **quiet)
        except Exception as e:  # ConnectionError, AuthenticationError, RuntimeError: all one line for the user
            msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise UserError(f"cannot connect to the Ray cluster at {address}: {msg}") from None
    finally:
        if callable(on_term) and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, on_term)       # over Ray's crash handler
    res = ray.cluster_resources()
    return (f"Ray cluster at {address} ({len(ray.nodes())} nodes, {int(res.get('CPU', 0))} CPUs, "
            f"{int(res.get('GPU', 0))} GPUs)")


def disconnect() -> None:
    """End the Ray connection (and an embedded Ray) that `connect` made; one made elsewhere stays."""
    global _started_here
    if _started_here and "ray" in sys.modules:
        import ray

        ray.shutdown()
    _started_here = False


def route_driver_prints() -> None:
    """Ray's driver-side prints (raylet warnings, worker output) to descriptor 2, not `sys.stdout`."""
    from ray._private import worker

    def to_fd2(data: dict, ignore_prefix: bool) -> None:
        prefix = f"({data.get('pid', 'ray')}) "
        text = "".join(f"{prefix}{line}\n" for line in data.get("lines", []))
        os.write(2, text.encode(errors="replace"))

    worker.print_to_stdstream = to_fd2
