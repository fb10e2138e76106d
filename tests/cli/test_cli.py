import json

import numpy as np
import pytest

from cmctd.cluster.cli import main
from cmctd.pointmaze.knowledge_file import shipped_path
from cmctd.pointmaze.world import MAZES


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_oracle_eval_is_perfect_on_every_task(tmp_path, capsys):
    out = tmp_path / "ev"
    code, stdout, _ = run_cli(capsys, "eval", "--maze", ",".join(MAZES), "--planner", "oracle",
                              "--tasks", "1-5", "--seeds", "0", "--out", str(out), "--no-png")
    assert code == 0
    data = json.loads((out / "results.json").read_text())
    assert len(data["runs"]) == 15
    assert all(r["success"] for r in data["runs"])
    assert all(r["steps_ratio"] >= 1.0 for r in data["runs"])  # never faster than physics allows
    assert [s["success_pct"] for s in data["summaries"]] == [100.0, 100.0, 100.0]
    assert "giant" in stdout and "100.0" in stdout


def test_eval_writes_png_for_custom_cells(tmp_path, capsys):
    out = tmp_path / "ev"
    code, _, _ = run_cli(capsys, "eval", "--maze", "medium", "--start-cell", "1,1", "--goal-cell", "6,6",
                         "--seeds", "0", "--out", str(out))
    assert code == 0
    pngs = list(out.glob("*.png"))
    assert len(pngs) == 1 and pngs[0].read_bytes()[:4] == b"\x89PNG"
    assert json.loads((out / "results.json").read_text())["runs"][0]["query"] == "1,1-6,6"


@pytest.mark.parametrize("argv, needle", [
    (["eval", "--maze", "huge"], "unknown world"),
    (["eval", "--env", "humanoidmaze-giant"], "unknown world 'humanoidmaze-giant'; choose one of: pointmaze-medium"),
    (["eval", "--env", "pointmaze-medium,cube-single", "--planner", "mctd"], "unknown planner 'mctd' for cube-single"),
    (["plan", "--env", "cube-single", "--vision", "v.pt"], "--vision is for visual worlds"),
    (["plan", "--env", "pointmaze-medium", "--controller", "c.pt"], "--controller is for cube worlds"),
    (["plan", "--env", "pointmaze-medium,pointmaze-large"], "name one world, not 2"),
    (["waypoints", "--env", "cube-single"], "cube-single has no waypoints"),
    (["knowledge", "--env", "cube-double"], "cube-double has no knowledge file"),
    (["waypoints", "--env", "visual-pointmaze-large"], "written with its knowledge file"),
    (["build-graph", "--env", "cube-single"], "this command is for pointmaze, visual, antmaze worlds"),
    (["eval", "--env", "cube-single-play-v0", "--noisy"], "--noisy is for PointMaze"),
    (["eval", "--maze", "medium", "--tasks", "6"], "task 6 is out of range"),
    (["eval", "--maze", "medium", "--start-cell", "0,0", "--goal-cell", "6,6"], "inside a wall"),
    (["eval", "--maze", "medium", "--start-cell", "1,1", "--goal-cell", "9,9"], "outside"),
    (["eval", "--maze", "medium", "--start-cell", "1,1"], "both --start-cell and --goal-cell"),
    (["eval", "--maze", "medium", "--start-cell", "a,b", "--goal-cell", "1,1"], "cannot read cell"),
    (["eval", "--maze", "medium", "--planner", "magic"], "unknown planner"),
    (["dataset", "--maze", "medium", "--stats", "--out", "/nonexistent/x.npz"], "does not exist"),
    (["plan", "--maze", "medium", "--composer", "preplan", "--graph", "/nonexistent/g.msgpack"], "does not exist"),
    (["plan", "--maze", "medium", "--composer", "distributed", "--backend", "gpu"], "unknown backend"),
    (["plan", "--maze", "medium", "--epsilon", "-1"], "--epsilon must be positive"),
    (["plan", "--maze", "medium", "--address", "nonsense"], "is not HOST:PORT"),
    (["plan", "--maze", "medium", "--composer", "magic"], "unknown planner"),
    (["build-graph", "--maze", "medium", "--backend", "x"], "unknown backend"),
    (["build-graph"], "name one world"),
    (["train-vision", "--env", "visual-pointmaze-medium", "--inverse-only"], "--inverse-only retrains"),
    (["build-graph", "--maze", "medium", "--env", "visual-pointmaze-medium"], "name one world"),
    (["build-graph", "--maze", "medium", "--vision", "v.pt"], "--vision is for visual worlds"),
    (["build-graph", "--env", "visual-pointmaze-medium", "--knowledge", "map"], "is for PointMaze"),
    (["plan", "--env", "visual-pointmaze-medium", "--composer", "preplan", "--graph", "/nonexistent/g.msgpack"],
     "does not exist"),
    (["plan", "--maze", "medium", "--composer", "online", "--knowledge", "oracle"], "unknown knowledge mode"),
    (["build-graph", "--maze", "medium", "--knowledge", "x"], "unknown knowledge mode"),
    (["plan", "--maze", "medium", "--composer", "online", "--knowledge-file", "/nonexistent/k.npz"], "does not exist"),
    (["eval", "--maze", "large", "--planner", "online", "--knowledge-file", str(shipped_path("medium"))],
     "is for maze 'medium', not 'large'"),
    (["knowledge", "--maze", "medium", "--dataset", "/nonexistent/d.npz"], "no dataset"),
    (["plan", "--maze", "medium", "--composer", "online", "--samples", "100000000"], "is more than 4,096"),
    (["eval", "--maze", "medium", "--seeds", "0-99999999"], "names more than 10,000 values"),
    (["plan", "--maze", "medium", "--composer", "online", "--out", "/proc/x"], "cannot write to /proc/x"),
    (["build-graph", "--maze", "medium", "--out", "/proc/x/g.msgpack"], "cannot write to /proc/x"),
    (["knowledge", "--maze", "medium", "--out", "/proc/x/k.npz"], "cannot write to /proc/x"),
    (["train", "--maze", "medium", "--out", "/proc/x/m.pt"], "cannot write to /proc/x"),
    (["plan", "--maze", "medium", "--no-such-flag"], "unrecognized arguments"),
])
def test_bad_input_is_one_line_exit_2(argv, needle, capsys, tmp_path):
    code, _, err = run_cli(capsys, *argv, *(["--out", str(tmp_path / "o")] if argv[0] == "eval" else []))
    assert code == 2
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0]


def test_nonsense_number_is_one_argparse_line(capsys):
    code, _, err = run_cli(capsys, "eval", "--maze", "medium", "--seeds", "5-1")
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: argument --seeds")


def test_eval_into_an_unwritable_folder_fails_before_any_run(tmp_path, capsys):
    blocked = tmp_path / "file"
    blocked.write_text("a file where the folder would go")
    code, out, err = run_cli(capsys, "eval", "--maze", "medium", "--planner", "oracle", "--tasks", "1",
                             "--seeds", "0", "--out", str(blocked / "o"))
    assert code == 2 and err.startswith("error: cannot write to") and "run" not in out
    assert blocked.read_text() == "a file where the folder would go"


def test_corrupt_and_wrong_maze_dataset_files(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    (tmp_path / "bad-val.npz").write_bytes(b"garbage")
    code, _, err = run_cli(capsys, "dataset", "--maze", "medium", "--stats", "--out", str(bad))
    assert code == 2 and "cannot read dataset file" in err and len(err.strip().splitlines()) == 1

    wrong = tmp_path / "w.npz"
    code, _, _ = run_cli(capsys, "dataset", "--maze", "large", "--out", str(wrong), "--episodes", "2",
                         "--val-episodes", "1")
    assert code == 0
    code, _, err = run_cli(capsys, "dataset", "--maze", "giant", "--stats", "--out", str(wrong))
    assert code == 2 and "is for 'large'" in err

    # Without the cmctd record, the positions give a foreign maze away.
    with np.load(wrong) as f:
        stripped = {k: f[k] for k in f.files if k not in ("cmctd_world", "cmctd_maze")}
    np.savez(tmp_path / "s.npz", **stripped)
    np.savez(tmp_path / "s-val.npz", **stripped)
    code, _, err = run_cli(capsys, "dataset", "--maze", "medium", "--stats", "--out", str(tmp_path / "s.npz"))
    assert code == 2 and "does not fit the medium maze" in err


def test_knowledge_command_refuses_a_tiny_dataset_and_keeps_the_old_file(tmp_path, capsys):
    data = tmp_path / "d.npz"
    code, _, _ = run_cli(capsys, "dataset", "--maze", "medium", "--out", str(data), "--episodes", "10",
                         "--val-episodes", "1")
    assert code == 0
    out = tmp_path / "k.npz"
    out.write_bytes(b"an earlier file")
    code, _, err = run_cli(capsys, "knowledge", "--maze", "medium", "--dataset", str(data), "--out", str(out))
    assert code == 2 and "at least 100 episodes" in err and len(err.strip().splitlines()) == 1
    assert out.read_bytes() == b"an earlier file"
    damaged = tmp_path / "damaged.npz"
    damaged.write_bytes(shipped_path("medium").read_bytes()[:-40])
    code, _, err = run_cli(capsys, "plan", "--maze", "medium", "--composer", "online", "--knowledge-file",
                           str(damaged), "--out", str(tmp_path / "p"))
    assert code == 2 and err.startswith("error:") and "damaged" in err


def test_help_lists_commands(capsys):
    code, out, _ = run_cli(capsys, "--help")
    assert code == 0
    assert "dataset" in out and "eval" in out


def test_graph_composers_in_process_through_the_cli(tmp_path, capsys):
    """build-graph, then preplan and distributed queries, all with --backend inprocess and tiny limits."""
    graph = tmp_path / "medium.msgpack"
    small = ["--samples", "8", "--backend", "inprocess"]
    code, out, _ = run_cli(capsys, "build-graph", "--maze", "medium", "--out", str(graph), "--edge-iterations", "1",
                           *small)
    assert code == 0 and graph.is_file() and "pairs" in out
    summary = json.loads(graph.with_suffix(".json").read_text())
    assert summary["pairs"] > 0 and summary["edges"] > 0
    code, out, _ = run_cli(capsys, "build-graph", "--maze", "medium", "--out", str(graph), *small,
                           "--edge-iterations", "1")
    assert code == 0 and json.loads(graph.with_suffix(".json").read_text())["pairs_built_now"] == 0  # resumed: done
    for composer in ("preplan", "distributed"):
        code, out, err = run_cli(capsys, "plan", "--maze", "medium", "--start-cell", "1,1", "--goal-cell", "2,2",
                                 "--composer", composer, "--graph", str(graph), "--tree-iterations", "2",
                                 "--query-iterations", "2", *small, "--out", str(tmp_path / composer))
        assert code == 0, err
        assert "SUCCESS" in out and "runtime: in-process" in out
        record = json.loads(next((tmp_path / composer).glob("*.json")).read_text())
        assert record["success"] and record["stats"]["reason"] == "fits"
        assert next((tmp_path / composer).glob("*.png")).read_bytes()[:4] == b"\x89PNG"
    graph.write_bytes(graph.read_bytes()[:-7])
    code, _, err = run_cli(capsys, "plan", "--maze", "medium", "--task", "1", "--composer", "preplan",
                           "--graph", str(graph), *small)
    assert code == 2 and "truncated" in err and len(err.strip().splitlines()) == 1


def test_graph_build_starts_one_tree_actor_per_pending_pair():
    from cmctd.cluster.commands.build_graph import MAX_TREES, tree_actors

    assert tree_actors(81, None) == 81                  # giant's pruned pairs: one actor each
    assert tree_actors(2415, None) == MAX_TREES         # every pair: a pool of MAX_TREES actors
    assert tree_actors(81, 16) == 16 and tree_actors(5, 16) == 5
    assert tree_actors(0, None) == 0                    # a finished graph starts no actor


def test_random_pairs_through_eval(tmp_path, capsys):
    out = tmp_path / "ev"
    code, _, _ = run_cli(capsys, "eval", "--maze", "medium", "--planner", "oracle", "--random-pairs", "4",
                         "--seeds", "0", "--out", str(out), "--no-png")
    assert code == 0
    runs = json.loads((out / "results.json").read_text())["runs"]
    assert len(runs) == 4 and all(r["success"] and r["knowledge"] == "oracle" for r in runs)
    code, _, err = run_cli(capsys, "eval", "--maze", "medium", "--random-pairs", "3", "--tasks", "1",
                           "--out", str(out))
    assert code == 2 and "not both" in err


def test_one_eval_runs_worlds_of_different_families(tmp_path, capsys):
    """`--env` takes OGBench's dataset names and short forms, of any families in one list; each world runs
    its family's default planner and results record it under one field."""
    out = tmp_path / "ev"
    code, stdout, err = run_cli(capsys, "eval", "--env", "pointmaze-medium-stitch-v0,cube-single", "--tasks", "1",
                                "--seeds", "0", "--budget", "2", "--out", str(out), "--no-png")
    assert code == 0, err
    data = json.loads((out / "results.json").read_text())
    assert [(r["world"], r["planner"]) for r in data["runs"]] == [("pointmaze-medium", "oracle"),
                                                                  ("cube-single", "online")]
    assert [s["world"] for s in data["summaries"]] == ["pointmaze-medium", "cube-single"]
    assert data["worlds"]["cube-single"]["planner_checkpoint"]
    assert "pointmaze-medium" in stdout and "cube-single" in stdout
    # each planner's knowledge under the table, as the planner says it (the cube's is not PointMaze's)
    assert "knowledge data: learned from the play dataset" in stdout and "knowledge oracle (privileged" in stdout


def test_maze_is_a_deprecated_short_form_of_env(capsys):
    for command in ("plan", "eval", "dataset", "train", "knowledge", "waypoints", "build-graph"):
        code, out, _ = run_cli(capsys, command, "--help")
        assert code == 0 and "deprecated short form of --env pointmaze-MAZE" in " ".join(out.split())
