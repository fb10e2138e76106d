"""The visual worlds through the command line: bad input is one error line (exit 2)."""

import os
import subprocess
import sys

from tests.tiny_visual import NAME, _flags

from cmctd.cluster.cli import main


def test_bad_visual_input_is_one_error_line(tiny, tmp_path, capsys):
    from cmctd.diffusion.model import shipped_checkpoint

    world, files = tiny
    flags = _flags(files)
    cases = [
        # a PointMaze planner for the visual env, and the visual planner for PointMaze
        [*flags[:4], "--checkpoint", str(shipped_checkpoint("medium")), "--knowledge-file", str(files["knowledge"])],
        ["--maze", "medium", "--checkpoint", str(files["planner"])],
        # a planner checkpoint named as the vision checkpoint
        ["--env", NAME, "--vision", str(files["planner"]), "--checkpoint", str(files["planner"])],
        [*flags, "--knowledge", "map"],
        [*flags, "--planner", "distributed-nonsense"],
    ]
    for extra in cases:
        code = main(["eval", *extra, "--planner" if "--planner" not in extra else "--seeds",
                     "online" if "--planner" not in extra else "0", "--tasks", "1", "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and err[0].startswith("error:"), (extra, err)
    env = dict(os.environ, MUJOCO_GL="osmesa")
    r = subprocess.run([sys.executable, "-m", "cmctd.cluster.cli", "dataset", "--env", NAME, "--out",
                        str(tmp_path / "d.npz")], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "MUJOCO_GL=egl" in r.stderr and len(r.stderr.strip().splitlines()) == 1
