"""cmctd: Compositional Monte Carlo Tree Diffusion, the algorithm and the worlds (no Ray here)."""

import os

__version__ = "0.1.0"

# Offscreen rendering (the visual worlds' frames) goes through EGL unless the user chose another MuJoCo GL
# back end; MuJoCo reads this once, when it is first imported, so it is set before anything imports it.
os.environ.setdefault("MUJOCO_GL", "egl")
