"""The visual planners plan from frames end to end: Online, Replan and the graph composers over the
vision's waypoints (tiny data: 60-step episodes instead of 1000, models trained a few steps)."""

import json

import numpy as np

from tests.tiny_visual import NAME, _flags

from cmctd.cluster.cli import main
from cmctd.visual.vision import load_vision


def test_eval_plans_from_frames_end_to_end(tiny, tmp_path):
    world, files = tiny
    out = tmp_path / "eval"
    code = main(["eval", *_flags(files), "--planner", "online,replan", "--tasks", "1", "--seeds", "0",
                 "--max-steps", "12", "--budget", "2", "--samples", "4", "--out", str(out)])
    assert code == 0
    res = json.loads((out / "results.json").read_text())
    assert [s["planner"] for s in res["summaries"]] == ["online", "replan"]
    assert all(r["steps"] > 0 and "success" in r for r in res["runs"])
    assert res["vision_checkpoint"] and res["knowledge_detail"]["state_dim"] == 10
    assert len(list(out.glob("*.png"))) == 2


def test_visual_graph_composers_plan_from_frames_over_the_vision_s_waypoints(tiny, tmp_path):
    """`train --env` wrote the waypoints beside the knowledge file: 3 whole states of its vision checkpoint;
    `build-graph --env` grew the Preplan graph over them (plans of states); eval runs both graph composers."""
    from cmctd.search import graph_file

    world, files = tiny
    record = json.loads((files["root"] / f"{NAME}-waypoints.json").read_text())
    assert record["vision"] == load_vision(files["vision"], NAME).content_hash
    assert np.asarray(record["waypoints"]).shape == (3, 10)
    graph = graph_file.read(files["graph"], NAME)
    assert graph.complete and len(graph.pairs) == 3 and graph.waypoints.shape == (3, 10)
    assert all(e.plan.shape[1] == 10 for e in graph.edges())
    out = tmp_path / "eval"
    code = main(["eval", *_flags(files), "--planner", "distributed,preplan", "--graph", str(files["graph"]),
                 "--backend", "inprocess", "--tree-iterations", "2", "--query-iterations", "2", "--tasks", "1",
                 "--seeds", "0", "--max-steps", "12", "--samples", "4", "--out", str(out)])
    assert code == 0
    res = json.loads((out / "results.json").read_text())
    assert [s["planner"] for s in res["summaries"]] == ["distributed", "preplan"]
    assert all(r["steps"] > 0 and r["stats"]["trees"] >= 1 for r in res["runs"])
    dc = res["runs"][0]["stats"]
    assert dc["trees"] == 4 and dc["searches"] >= 1          # the agent's state + 3 waypoints
