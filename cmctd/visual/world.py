"""The Visual PointMaze worlds: OGBench's PointMaze medium and large observed as 64×64 RGB frames.

The frames are OGBench's own pixel observations (`ob_type='pixels'`: a fixed top-down view of the
whole maze, a colour-gradient floor that tells places apart, the agent a ~2-pixel ball, no goal
marker), rendered offscreen through EGL. Only the frame is observed: the velocity is not, and the
position only as far as a learned estimator reads it from the frame (a POMDP).

Rendering: as shipped, Mesa's software GL renders ~15-24 frames/s here (shadows, reflections and 4×
multisampling); every frame of this project is rendered with those three off (`fast_renderer`, ~215
frames/s on one core), datasets and evaluation alike, so the planner never sees frames of another
look. The true position is read from the simulator for the evaluator, the data generator (recorded as
`qpos` beside the frames) and the pictures only.
"""

from __future__ import annotations

from dataclasses import dataclass

from cmctd.errors import UserError
from cmctd.envs import make_env
from cmctd.pointmaze.world import load_world

VISUAL_ENVS = ("visual-pointmaze-medium", "visual-pointmaze-large")
FRAME = (64, 64, 3)
#: How every frame is rendered (recorded in dataset statistics and results).
RENDERING = {"shadows": False, "reflections": False, "multisampling": 0, "size": list(FRAME)}


@dataclass(frozen=True)
class VisualWorld:
    """name: e.g. 'visual-pointmaze-medium'; maze: the PointMaze map it shows."""

    name: str
    maze: str

    @property
    def env_id(self) -> str:
        return f"pointmaze-{self.maze}-v0"

    @property
    def dataset_name(self) -> str:
        return f"{self.name}-navigate-v0"

    @property
    def world(self):
        """The PointMaze world (map, tasks): for the evaluator, the data generator and pictures only."""
        return load_world(self.maze)

    def make_env(self, **kwargs):
        """A fresh real OGBench env observed as frames, rendered the project's way (`fast_renderer`)."""
        try:
            env = make_env(self.env_id, ob_type="pixels", width=FRAME[1], height=FRAME[0], **kwargs)
            fast_renderer(env)
        except UserError:
            raise
        except Exception as e:  # no EGL library, no display back end, a GL context that cannot be made
            raise UserError(f"cannot render {self.name} frames offscreen ({type(e).__name__}: {e}); this needs "
                            f"MuJoCo's EGL back end: set MUJOCO_GL=egl and install an EGL library (Mesa's "
                            f"libegl1 works without a GPU)") from None
        return env


def fast_renderer(env) -> None:
    """Replace the env's renderer by one without shadows, reflections and multisampling."""
    import mujoco

    u = env.unwrapped
    u.model.vis.quality.offsamples = 0             # read when a renderer's framebuffer is made
    if u.custom_renderer is not None:
        u.custom_renderer.close()
    u.custom_renderer = mujoco.Renderer(u.model, width=FRAME[1], height=FRAME[0])
    u.custom_renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    u.custom_renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0


def load_visual_world(name: str) -> VisualWorld:
    """The visual world `name` (visual-pointmaze-medium or visual-pointmaze-large)."""
    if name not in VISUAL_ENVS:
        raise UserError(f"unknown env {name!r}; choose one of: {', '.join(VISUAL_ENVS)}")
    return VisualWorld(name, name.rsplit("-", 1)[1])
