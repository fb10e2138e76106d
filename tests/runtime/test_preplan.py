"""The Preplan Composer on a tiny maze with the line sampler: graph build, resume after a killed
driver, graph-file errors, and queries on the built graph."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from tests.line_sampler import LineSampler
from tests.runtime.test_distributed import GEOMETRY, KNOWLEDGE

from cmctd.search import graph_file
from cmctd.errors import UserError
from cmctd.search.tree import SearchSpec
from cmctd.runtime.backend import LocalBackend
from cmctd.runtime.graph_search import SearchSettings, run_search
from cmctd.runtime.trees import LocalTrees
from cmctd.runtime.preplan import BuildSettings, build_graph, waypoint_pairs

CELLS = [(1, 1), (1, 3), (1, 5), (3, 5), (3, 3), (3, 1), (5, 1), (5, 3), (5, 5)]
WAYPOINTS = np.array([GEOMETRY.ij_to_xy(c) for c in CELLS])
SPEC = SearchSpec(target=(0.0, 0.0), guidance=(0.0, 1.0, 4.0), samples=12)
SETTINGS = BuildSettings(iterations=20, max_concat=2)
HORIZON = LineSampler.horizon


def build(path, **kw):
    return build_graph(KNOWLEDGE, WAYPOINTS, SPEC, HORIZON, SETTINGS, LocalBackend(LineSampler()), path,
                       "ckpt-hash", **kw)


def test_pruned_pairs_are_the_neighbours_along_the_maze():
    reach = SETTINGS.max_concat * HORIZON
    pairs = waypoint_pairs(KNOWLEDGE, WAYPOINTS, reach)
    # the S corridor visits the waypoints in order 0 1 2 3 4 5 6 7 8: exactly its consecutive pairs remain
    assert pairs == [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 6), (6, 7), (7, 8)]
    assert waypoint_pairs(KNOWLEDGE, WAYPOINTS, 3 * reach) == pairs     # longer reach: still no shortcuts
    within = waypoint_pairs(KNOWLEDGE, WAYPOINTS, 3 * reach, "reach")
    assert set(pairs) < set(within) and (0, 2) in within and (0, 5) not in within   # (0, 5): behind a wall
    assert len(waypoint_pairs(KNOWLEDGE, WAYPOINTS, 0, "all")) == 36


def test_build_writes_every_pair_and_the_edges_join_the_maze(tmp_path):
    path = tmp_path / "s.msgpack"
    graph = build(path)
    assert graph.complete
    back = graph_file.read(path, "s", "ckpt-hash")
    assert back.complete and len(back.edges()) == len(graph.edges()) > 0
    for e in back.edges():
        a, b, cost, plan = e.a, e.b, e.cost, e.plan
        assert np.linalg.norm(plan[-1] - WAYPOINTS[b]) < 1.0 and len(plan) - 1 == cost
        assert not GEOMETRY.segment_hits_wall(plan[:-1], plan[1:]).any()


def test_interrupted_build_resumes_without_losing_an_edge(tmp_path):
    full = build(tmp_path / "full.msgpack")
    path = tmp_path / "part.msgpack"
    seen = []

    def interrupt(graph, pair, edges):
        seen.append(pair)
        if len(seen) == 3:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        build(path, on_pair=interrupt)
    part = graph_file.read(path, "s", "ckpt-hash")
    assert len(part.done) == 3 and not part.complete
    with open(path, "ab") as f:                 # and a record half-written when the driver died
        f.write(b"\x82\xa4pair\x92\x01")
    with pytest.raises(UserError, match="truncated"):
        graph_file.read(path, "s", "ckpt-hash")
    done = build(path)
    assert done.complete and set(done.done) == set(full.done)
    assert done.edges() == full.edges()


def test_killed_driver_loses_no_finished_pair(tmp_path):
    path = tmp_path / "killed.msgpack"
    script = textwrap.dedent(f"""
        import sys; sys.path.insert(0, {str(Path(__file__).parents[2])!r})
        from tests.line_sampler import LineSampler
        from tests.runtime import test_preplan as t
        from cmctd.runtime.backend import LocalBackend
        from cmctd.runtime.preplan import build_graph
        build_graph(t.KNOWLEDGE, t.WAYPOINTS, t.SPEC, t.HORIZON, t.SETTINGS, LocalBackend(LineSampler(0.05)),
                    {str(path)!r}, "ckpt-hash")
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=os.getcwd())
    deadline = time.time() + 60
    while time.time() < deadline:
        if path.exists() and len(graph_file.read(path, "s", "ckpt-hash", allow_partial=True).done) >= 2:
            break
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = graph_file.read(path, "s", "ckpt-hash", allow_partial=True)
    assert 2 <= len(before.done) < len(before.pairs)
    after = build(path)
    assert after.complete
    for pair, edges in before.done.items():                 # what was on disk is kept as it was
        assert after.done[pair] == edges


@pytest.mark.parametrize("damage, message", [
    (lambda raw: b"", "empty or not a plan graph"),
    (lambda raw: b"\x00\x01garbage" * 10, "not a cmctd plan graph"),
    (lambda raw: raw[: len(raw) // 2], "truncated"),
    (lambda raw: raw.replace(b"cmctd-plan-graph", b"other-plan-graph"), "not a cmctd plan graph"),
])
def test_damaged_graph_file_is_one_clear_error(tmp_path, damage, message):
    path = tmp_path / "g.msgpack"
    build(path)
    path.write_bytes(damage(path.read_bytes()))
    with pytest.raises(UserError, match=message):
        graph_file.read(path, "s", "ckpt-hash")


def test_graph_file_of_another_maze_version_or_checkpoint_is_refused(tmp_path):
    import msgpack

    path = tmp_path / "g.msgpack"
    build(path)
    with pytest.raises(UserError, match="for maze 's', not 'giant'"):
        graph_file.read(path, "giant", "ckpt-hash")
    with pytest.raises(UserError, match="checkpoint"):
        graph_file.read(path, "s", "another-hash")
    unpacker = msgpack.Unpacker(strict_map_key=False)
    unpacker.feed(path.read_bytes())
    header, rest = next(unpacker), path.read_bytes()[unpacker.tell():]
    path.write_bytes(msgpack.packb({**header, "version": 99}) + rest)
    with pytest.raises(UserError, match="version 99"):
        graph_file.read(path, "s", "ckpt-hash")


def test_query_on_the_built_graph_reaches_the_goal(tmp_path):
    from cmctd.runtime.preplan import PreplanComposer

    graph = build(tmp_path / "g.msgpack")
    composer = PreplanComposer(LocalBackend(LineSampler()), graph, SPEC, HORIZON, KNOWLEDGE,
                               SearchSettings(iterations=20, per_call=1), neighbours=2)

    class FakeEpisode:   # the composer reads only where the agent is and the goal (never the world)
        states = [GEOMETRY.ij_to_xy((1, 1)) + np.array([0.5, 0.3])]
        target = goal_xy = GEOMETRY.ij_to_xy((5, 5)) + np.array([-0.4, 0.2])

    job = composer.job(FakeEpisode, np.random.default_rng(0))
    result = run_search(job, LocalTrees(LineSampler()), run_id=1)
    assert result.success and result.path[0] == len(WAYPOINTS) and result.path[-1] == len(WAYPOINTS) + 1
    assert len(result.path) >= 4                                 # start -> waypoints ... -> goal
    assert np.linalg.norm(result.plan[-1] - FakeEpisode.goal_xy) < 1.0
    assert not GEOMETRY.segment_hits_wall(result.plan[:-1], result.plan[1:]).any()
    again = run_search(composer.job(FakeEpisode, np.random.default_rng(0)), LocalTrees(LineSampler()), 1)
    assert np.array_equal(again.plan, result.plan)
