"""The Preplan Composer's plan graph on disk: msgpack records, appended as the build goes.

The file is a stream of msgpack maps: first a header (format, version, maze, the checkpoint's content
hash, the waypoints, the build settings, the pair list), then one record per finished waypoint pair
with the edges it found (a, b, cost, plan as float32 bytes). Each record is written with one `write` and
flushed to disk, so an interrupted build (Ctrl-C, a killed driver) loses at most the pair in flight and
a new build resumes after the last whole record. Nothing is ever unpickled: msgpack holds only maps,
lists, numbers, strings and bytes.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import msgpack
import numpy as np

from cmctd.search.connectivity import Edge
from cmctd.artifacts import SHIPPED_GRAPHS, cache_dir, find_artifact
from cmctd.errors import UserError

FORMAT = "cmctd-plan-graph"
VERSION = 1
SHIPPED_DIR = SHIPPED_GRAPHS


def _name(maze: str, knowledge: str) -> str:
    """`giant.msgpack` for the default (data) knowledge, `giant-map.msgpack` for another mode."""
    return f"{maze}.msgpack" if knowledge == "data" else f"{maze}-{knowledge}.msgpack"


def default_path(maze: str, knowledge: str = "data") -> Path:
    """Where `build-graph` writes by default, and the first place a query looks."""
    return cache_dir() / "graphs" / _name(maze, knowledge)


def shipped_path(maze: str, knowledge: str = "data") -> Path:
    return SHIPPED_DIR / _name(maze, knowledge)


def find(maze: str, path: Path | None = None, knowledge: str = "data", world_flag: str | None = None) -> Path:
    """The graph file a query uses: `path`, else the user's built one, else the shipped one.
    `world_flag`: how build-graph names the world (default `--maze MAZE`)."""
    flag = "" if knowledge == "data" else f" --knowledge {knowledge}"
    return find_artifact(path, default_path(maze, knowledge), shipped_path(maze, knowledge),
                         f"no plan graph for {maze} ({knowledge} knowledge); build it with `cmctd-cluster "
                         f"build-graph {world_flag or '--maze ' + maze}{flag}` (or name one with --graph FILE)")


@dataclass
class PlanGraph:
    """What a graph file holds: header fields, and the edges of every finished pair."""

    maze: str
    checkpoint: str
    waypoints: np.ndarray
    settings: dict
    pairs: list[tuple[int, int]]
    done: dict[tuple[int, int], list[Edge]] = field(default_factory=dict)
    truncated: bool = False
    good_bytes: int = 0

    @property
    def complete(self) -> bool:
        return len(self.done) == len(self.pairs)

    def edges(self) -> list[Edge]:
        """The cheapest edge per (a, b) over all finished pairs."""
        best: dict[tuple[int, int], Edge] = {}
        for edges in self.done.values():
            for e in edges:
                if (e.a, e.b) not in best or e.cost < best[e.a, e.b].cost:
                    best[e.a, e.b] = e
        return sorted(best.values(), key=lambda e: (e.a, e.b))


def _pack_edge(e: Edge) -> list:
    plan = np.ascontiguousarray(e.plan, dtype=np.float32)
    return [int(e.a), int(e.b), int(e.cost), plan.shape[0], plan.tobytes()]


def _unpack_edge(e) -> Edge:
    a, b, cost, n, raw = e
    return Edge(int(a), int(b), int(cost), np.frombuffer(raw, dtype=np.float32).reshape(int(n), -1).astype(np.float64))


def create(path: Path, graph: PlanGraph) -> None:
    """Start a new file with `graph`'s header (replacing any file there)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = {"format": FORMAT, "version": VERSION, "maze": graph.maze, "checkpoint": graph.checkpoint,
              "waypoints": np.asarray(graph.waypoints, dtype=np.float64).tolist(), "settings": graph.settings,
              "pairs": [list(p) for p in graph.pairs]}
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(msgpack.packb(header))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def append_pair(path: Path, pair: tuple[int, int], edges, stats: dict | None = None) -> None:
    """Record one finished pair and its edges (`Edge`s with plans), durably, in one write."""
    record = {"pair": [int(pair[0]), int(pair[1])], "edges": [_pack_edge(e) for e in edges],
              "stats": stats or {}}
    with open(path, "ab") as f:
        f.write(msgpack.packb(record))
        f.flush()
        os.fsync(f.fileno())


def drop_partial_tail(path: Path, graph: PlanGraph) -> None:
    """Cut a half-written last record off (before a build appends after it)."""
    if graph.truncated:
        with open(path, "r+b") as f:
            f.truncate(graph.good_bytes)
        graph.truncated = False


def read(path: Path, maze: str | None = None, checkpoint: str | None = None, *, allow_partial: bool = False) -> PlanGraph:
    """Load and check a graph file. Errors are one `UserError` line: missing, not a graph file,
    another version, another maze or checkpoint, or truncated (unless `allow_partial`, as a resuming
    build does: the half-written last record is then ignored)."""
    path = Path(path)
    hint = f"rebuild it with `cmctd-cluster build-graph --maze {maze or 'MAZE'} --out {path}`"
    if not path.is_file():
        raise UserError(f"graph file {path} does not exist; build it with "
                        f"`cmctd-cluster build-graph --maze {maze or 'MAZE'}`")
    raw = path.read_bytes()
    unpacker = msgpack.Unpacker(strict_map_key=False)
    unpacker.feed(raw)
    try:
        header = next(unpacker)
    except (StopIteration, ValueError, msgpack.ExtraData, msgpack.FormatError, msgpack.StackError):
        raise UserError(f"graph file {path} is empty or not a plan graph; {hint}") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise UserError(f"{path} is not a cmctd plan graph file; {hint}")
    if header.get("version") != VERSION:
        raise UserError(f"graph file {path} has format version {header.get('version')}, this cmctd reads "
                        f"version {VERSION}; {hint}")
    if maze is not None and header.get("maze") != maze:
        raise UserError(f"graph file {path} is for maze {header.get('maze')!r}, not {maze!r}")
    if checkpoint is not None and header.get("checkpoint") != checkpoint:
        raise UserError(f"graph file {path} was built with checkpoint {str(header.get('checkpoint'))[:12]}…, "
                        f"not the one in use ({checkpoint[:12]}…); {hint}")
    try:
        graph = PlanGraph(header["maze"], header["checkpoint"], np.asarray(header["waypoints"], dtype=np.float64),
                          dict(header["settings"]), [tuple(p) for p in header["pairs"]])
    except (KeyError, TypeError, ValueError):
        raise UserError(f"graph file {path} has a damaged header; {hint}") from None
    good = unpacker.tell()
    try:
        for record in unpacker:
            pair = tuple(record["pair"])
            graph.done[pair] = [_unpack_edge(e) for e in record["edges"]]
            good = unpacker.tell()
    except (ValueError, KeyError, TypeError, msgpack.FormatError, msgpack.StackError):
        raise UserError(f"graph file {path} is corrupt after {len(graph.done)} pairs; {hint}") from None
    if good < len(raw):
        if not allow_partial:
            raise UserError(f"graph file {path} is truncated after {len(graph.done)} of {len(graph.pairs)} pairs; "
                            f"run `cmctd-cluster build-graph --maze {graph.maze} --out {path}` to resume it")
        graph.truncated = True
    graph.good_bytes = good
    return graph
