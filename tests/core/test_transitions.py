"""A generator's recorded steps: OGBench's fields in order, frames kept as uint8, a short split refused."""

import numpy as np
import pytest

from cmctd.planning.dataset_file import FIELDS
from cmctd.planning.transitions import Transitions


def _info(k: int) -> dict:
    return {"prev_qpos": np.full(3, k, np.float64), "prev_qvel": np.full(2, -k, np.float64), "success": False}


def test_steps_are_recorded_in_order_with_ogbench_fields_and_dtypes():
    record = Transitions(3)
    for k in range(3):
        record.add(np.full((4, 4, 3), k, np.uint8), np.array([k, k + 0.5]), k == 2, _info(k))
    out = record.arrays()
    assert set(out) == set(FIELDS)
    assert out["observations"].dtype == np.uint8 and out["observations"].shape == (3, 4, 4, 3)
    assert out["qpos"].dtype == np.float32 and out["qpos"].shape == (3, 3)
    assert out["terminals"].tolist() == [False, False, True]
    assert out["actions"][:, 1].tolist() == [0.5, 1.5, 2.5]
    assert out["qvel"][:, 0].tolist() == [0.0, -1.0, -2.0]


def test_a_split_with_steps_missing_is_refused():
    record = Transitions(2)
    record.add(np.zeros(2), np.zeros(2), False, _info(0))
    with pytest.raises(RuntimeError, match="1 steps recorded of the split's 2"):
        record.arrays()
