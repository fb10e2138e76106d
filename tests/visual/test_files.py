"""A visual world's learned files belong together: waypoints of another vision checkpoint are refused."""

import json

from tests.tiny_visual import NAME, _flags

from cmctd.cluster.cli import main


def test_another_vision_s_waypoints_are_refused(tiny, tmp_path, capsys):
    world, files = tiny
    other = tmp_path / "other"
    other.mkdir()
    record = json.loads((files["root"] / f"{NAME}-waypoints.json").read_text())
    (other / f"{NAME}-waypoints.json").write_text(json.dumps({**record, "vision": "0" * 64}))
    (other / f"{NAME}-knowledge.npz").write_bytes(files["knowledge"].read_bytes())
    flags = [*_flags(files)[:-1], str(other / f"{NAME}-knowledge.npz")]
    code = main(["eval", *flags, "--planner", "distributed", "--backend", "inprocess", "--tasks", "1", "--seeds", "0",
                 "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "vision checkpoint 000000000000" in err[0], err
