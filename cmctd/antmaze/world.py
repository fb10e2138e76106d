"""The AntMaze worlds: OGBench's `antmaze-{medium,large,giant}-v0`, the PointMaze maps walked by its ant.

The maze (map, unit, the five evaluation tasks, the 0.5 success radius) is read from the real env
(`cmctd.pointmaze.world.read_world`), so the geometry the evaluator and the data generator use is the
one MuJoCo simulates. An observation is 29 numbers: qpos (x, y, torso height, torso quaternion w x y z,
8 joint angles) then qvel (14). The state a plan is made of is the ant's xy; the controller sees the
rest of the observation (OGBench's `ob[2:]`) and the offset to its subgoal.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from cmctd.envs import make_env
from cmctd.errors import UserError
from cmctd.pointmaze.world import World, read_world

MAZES = ("medium", "large", "giant")
ANT_ENVS = tuple(f"antmaze-{m}" for m in MAZES)
OBS_DIM = 29
ACTION_DIM = 8
#: Where the torso quaternion (w, x, y, z), the joint angles and the joint velocities sit in an observation.
QUATERNION = slice(3, 7)
JOINTS = slice(7, 15)
JOINT_VELOCITIES = slice(21, 29)
#: Torso heights outside which the ant has flipped or left the floor (OGBench's SAC episodes end there).
HEIGHT_LIMITS = (0.2, 1.0)


@dataclass(frozen=True)
class AntWorld:
    """name: 'antmaze-medium'; maze: the PointMaze map it walks ('medium')."""

    name: str
    maze: str

    @property
    def env_id(self) -> str:
        return f"{self.name}-v0"

    @property
    def world(self) -> World:
        """The maze (map, tasks, success radius), read from the ant env."""
        return _maze_world(self.name)

    def make_env(self, **kwargs):
        """A fresh real OGBench ant env (MuJoCo, headless)."""
        return make_env(self.env_id, **kwargs)

    # ---- what planners and the controller see of an observation ----------------------------------
    state_dim = 2
    action_dim = ACTION_DIM
    obs_dim = OBS_DIM

    def plan_states(self, obs: np.ndarray) -> np.ndarray:
        """The planned state of observations [..., 29]: the ant's xy."""
        return np.asarray(obs)[..., :2]

    def controller_obs(self, obs: np.ndarray, arm_frame: bool = False) -> np.ndarray:
        """What the controller sees: the observation without the ant's xy (OGBench's `ob[2:]`), so that a
        gait learned in one corridor serves every other."""
        return np.asarray(obs)[..., 2:]

    def controller_obs_dim(self, arm_frame: bool = False) -> int:
        return OBS_DIM - 2


@lru_cache(maxsize=None)
def _maze_world(name: str) -> World:
    return read_world(name, f"{name}-v0")


def load_ant_world(name: str) -> AntWorld:
    """The ant world `name` ('antmaze-medium', 'antmaze-large' or 'antmaze-giant')."""
    if name not in ANT_ENVS:
        raise UserError(f"unknown ant env {name!r}; choose one of: {', '.join(ANT_ENVS)}")
    return AntWorld(name, name.removeprefix("antmaze-"))


def torso_yaw(obs: np.ndarray) -> np.ndarray:
    """The torso's heading in the world frame (radians), from observations [..., 29]."""
    w, x, y, z = np.moveaxis(np.asarray(obs)[..., QUATERNION], -1, 0)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def flipped(obs: np.ndarray) -> np.ndarray:
    """Whether the torso is outside `HEIGHT_LIMITS` (fallen over, or thrown up)."""
    z = np.asarray(obs)[..., 2]
    return (z < HEIGHT_LIMITS[0]) | (z > HEIGHT_LIMITS[1])
