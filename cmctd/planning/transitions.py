"""One dataset split's OGBench fields, recorded step by step as a generator walks its episodes.

Every family's generator records a step as OGBench's collection scripts do: the observation the action
was chosen from, the action, whether the episode ends there, and the env's `prev_qpos` / `prev_qvel`
(the physical state before the step). The arrays are allocated at the first step, from its shapes, for
the number of steps the split has: frames stay uint8, everything else is float32.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np


class Transitions:
    """`steps` recorded steps of OGBench's per-step fields (`cmctd.planning.dataset_file.FIELDS`)."""

    def __init__(self, steps: int):
        self.steps = int(steps)
        self.count = 0
        self.fields: dict[str, np.ndarray] = {}

    def add(self, ob: np.ndarray, action: np.ndarray, terminal: bool, info: Mapping) -> None:
        """Record one step: `ob` before `action`, and the `info` the env returned for it."""
        values = {"observations": np.asarray(ob), "actions": np.asarray(action), "terminals": bool(terminal),
                  "qpos": np.asarray(info["prev_qpos"]), "qvel": np.asarray(info["prev_qvel"])}
        if not self.fields:
            for key, value in values.items():
                dtype = (bool if key == "terminals" else
                         np.uint8 if value.dtype == np.uint8 else np.float32)
                self.fields[key] = np.zeros((self.steps,) + np.shape(value), dtype)
        for key, value in values.items():
            self.fields[key][self.count] = value
        self.count += 1

    def arrays(self) -> dict[str, np.ndarray]:
        """The recorded fields; every step must have been recorded."""
        if self.count != self.steps:
            raise RuntimeError(f"{self.count} steps recorded of the split's {self.steps}")
        return dict(self.fields)
