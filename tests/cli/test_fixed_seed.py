"""Fixed-seed runs through the CLI, every family, against plans and executed paths recorded before the
world-family refactor (commit 58efb9f, `tests/data/fixed_seed_runs.*`): the same seed must still give
the same plans and the same executed path (to `TOLERANCE`: bit for bit until a MuJoCo release moved the
last digits), the same steps and the same search statistics (the cube runs with
`--whole-plans --no-gripper-rules`: the planners and the execution of that commit, the move search and
the tracking's gripper rules being the defaults since issue 26; the graph composers' runs with
`--first-fit`, the paper's stop at the first plan that fits, the default until issue 29 item 5). The PointMaze records
were recorded again on the retrained medium and large models of 2026-12-24, large's again on its 10× model (`python
tests/data/record_fixed_seed.py pm-`): the same code, another network."""

import json

import numpy as np
import pytest

from cmctd.cluster.cli import main
from tests.data.record_fixed_seed import read_records

#: How far a recorded number may move (metres; MuJoCo releases change the last digits of a simulated
#: position: mujoco 4.1.0 moved PointMaze medium task 2's final position by 8e-6, and the visual worlds' frames
#: moved a visual plan by 2e-4).
TOLERANCE = 1e-3
RECORDED, ARRAYS = read_records()


@pytest.mark.parametrize("name", sorted(RECORDED))
def test_a_fixed_seed_plans_and_executes_as_recorded(name, tmp_path, capsys):
    want = RECORDED[name]
    code = main([*want["argv"], "--out", str(tmp_path)])
    capsys.readouterr()
    assert code == (0 if want["success"] else 1)
    got = json.loads(next(tmp_path.glob("*.json")).read_text())
    assert len(got["plan"]) == want["plans"]
    for i, plan in enumerate(got["plan"]):
        assert np.allclose(np.asarray(plan), ARRAYS[f"{name}/plan{i}"], rtol=0, atol=TOLERANCE), f"plan {i} differs"
    assert np.allclose(np.asarray(got["executed"]), ARRAYS[f"{name}/executed"], rtol=0, atol=TOLERANCE)
    assert got["steps"] == want["steps"]
    # every recorded statistic as recorded (statistics added since, such as `expected_steps`, are new keys)
    assert {k: got["stats"].get(k) for k in want["stats"]} == want["stats"]
