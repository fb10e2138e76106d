"""The four cube-manipulation worlds (OGBench `cube-single` ... `cube-quadruple`) and their state layout.

A `CubeWorld` names the env and says where things sit in its 19 + 9 n dimensional state observation:
the arm's proprioception (joint positions and velocities, the effector's position, yaw and gripper),
then per cube its position, quaternion and yaw. Positions in the observation are OGBench's
`(xyz - (0.425, 0, 0)) * 10`; `world_xyz` undoes that. Everything here is what the observation shows,
so a planner may read it; OGBench's `info` fields are for the data generator and the evaluator only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cmctd.errors import UserError
from cmctd.envs import make_env

CUBE_ENVS = ("cube-single", "cube-double", "cube-triple", "cube-quadruple")
_COUNTS = {"cube-single": 1, "cube-double": 2, "cube-triple": 3, "cube-quadruple": 4}

#: OGBench's observation scaling of positions: ob = (xyz - XYZ_CENTER) * XYZ_SCALE.
XYZ_CENTER = np.array([0.425, 0.0, 0.0])
XYZ_SCALE = 10.0
PROPRIO_DIMS = 19
CUBE_DIMS = 9
JOINT_VELOCITIES = slice(6, 12)
EFFECTOR = slice(12, 15)
#: The effector's yaw (cos, sin), the gripper's opening and its contact flag.
GRIP = slice(15, 19)
GRIPPER_OPENING = 17
#: OGBench's observation scaling of the gripper opening (0 open .. 1 closed, times 3).
GRIPPER_SCALE = 3.0
#: Where a planned state has the gripper's opening (after the effector's xyz; 0 open, about 0.3-0.8 closed on a cube).
STATE_GRIP = 3
#: Where OGBench's 5-number arm action (dx, dy, dz, yaw, gripper) has the gripper's command.
ACTION_GRIP = 4

#: Play-data stacking probability per episode, drawn uniformly from this range (OGBench's play protocol).
STACK_PROBABILITY = {1: (0.0, 0.0), 2: (0.0, 0.25), 3: (0.05, 0.35), 4: (0.1, 0.5)}


@dataclass(frozen=True)
class CubeWorld:
    """name: e.g. 'cube-double'; cubes: how many; env_id: OGBench's id."""

    name: str
    cubes: int

    @property
    def env_id(self) -> str:
        return f"{self.name}-v0"

    @property
    def dataset_name(self) -> str:
        return f"{self.name}-play-v0"

    @property
    def obs_dim(self) -> int:
        return PROPRIO_DIMS + CUBE_DIMS * self.cubes

    def cube_obs(self, i: int) -> slice:
        """Where cube `i`'s part of the observation (position, quaternion, yaw) sits."""
        start = PROPRIO_DIMS + CUBE_DIMS * i
        return slice(start, start + CUBE_DIMS)

    def cube_position(self, i: int) -> slice:
        """Where cube `i`'s (scaled) position sits in the observation."""
        start = self.cube_obs(i).start
        return slice(start, start + 3)

    def cube_positions(self, obs: np.ndarray) -> np.ndarray:
        """World xyz of every cube, [..., cubes, 3], read from observations [..., obs_dim]."""
        obs = np.asarray(obs)
        scaled = np.stack([obs[..., self.cube_position(i)] for i in range(self.cubes)], axis=-2)
        return world_xyz(scaled)

    def effector_position(self, obs: np.ndarray) -> np.ndarray:
        """World xyz of the gripper's pinch point, [..., 3]."""
        return world_xyz(np.asarray(obs)[..., EFFECTOR])

    @property
    def state_dim(self) -> int:
        """Numbers in a planned state (`plan_states`): effector xyz, gripper opening, each cube's xyz."""
        return 4 + 3 * self.cubes

    def state_cubes(self, states: np.ndarray) -> np.ndarray:
        """[..., cubes, 3]: every cube's xyz in planned states [..., state_dim] (float64)."""
        states = np.asarray(states, dtype=np.float64)
        return states[..., 4:].reshape(states.shape[:-1] + (self.cubes, 3))

    def cube_dims(self, i: int) -> slice:
        """Where cube `i`'s xyz sits in a planned state."""
        return slice(4 + 3 * i, 7 + 3 * i)

    @property
    def offset_pairs(self) -> tuple[tuple[int, int], ...]:
        """The position pairs of a planned state whose offsets the planner's network sees (first dims):
        each cube against the effector (may it move?), each cube against each later one (stacking,
        collisions)."""
        cubes = [self.cube_dims(i).start for i in range(self.cubes)]
        return tuple((c, 0) for c in cubes) + tuple((a, b) for i, a in enumerate(cubes) for b in cubes[i + 1:])

    def plan_states(self, obs: np.ndarray) -> np.ndarray:
        """The states the planner models, from observations [..., obs_dim]: the effector's xyz and the
        gripper's opening (so a plan says where the arm goes to move a cube), then every cube's xyz;
        positions in world metres. Orientations and velocities are left to the controller."""
        obs = np.asarray(obs)
        cubes = self.cube_positions(obs).reshape(obs.shape[:-1] + (3 * self.cubes,))
        return np.concatenate([self.effector_position(obs), obs[..., GRIPPER_OPENING:GRIPPER_OPENING + 1]
                               / GRIPPER_SCALE, cubes], axis=-1)

    @property
    def arm_frame_dim(self) -> int:
        """Numbers in an observation in the arm's frame (`arm_frame_obs`)."""
        return len(range(PROPRIO_DIMS)[JOINT_VELOCITIES]) + len(range(PROPRIO_DIMS)[GRIP]) + CUBE_DIMS * self.cubes

    #: Numbers in an action (effector xyz, yaw, gripper).
    action_dim = 5

    def controller_obs(self, obs: np.ndarray, arm_frame: bool = False) -> np.ndarray:
        """What the low-level controller sees of observations: all of them, or in the arm's frame."""
        return self.arm_frame_obs(obs) if arm_frame else np.asarray(obs)

    def controller_obs_dim(self, arm_frame: bool = False) -> int:
        return self.arm_frame_dim if arm_frame else self.obs_dim

    def arm_frame_obs(self, obs: np.ndarray) -> np.ndarray:
        """Observations [..., obs_dim] without where the arm is in the world [..., 10 + 9 n]: the joint
        velocities, the effector's yaw, the gripper, then each cube relative to the effector (its offset,
        quaternion and yaw). A controller fed this sees a grasp from a stack as one from the table."""
        obs = np.asarray(obs)
        parts = [obs[..., JOINT_VELOCITIES], obs[..., GRIP]]
        for i in range(self.cubes):
            cube = obs[..., self.cube_obs(i)]
            parts += [cube[..., :3] - obs[..., EFFECTOR], cube[..., 3:]]
        return np.concatenate(parts, axis=-1)

    def one_cube_obs(self, obs: np.ndarray, i: int) -> np.ndarray:
        """Observations [..., obs_dim] as a one-cube world's [..., 28]: the arm's proprioception and cube
        `i` (what the move planner and the cube-wise controller see)."""
        obs = np.asarray(obs)
        return np.concatenate([obs[..., :PROPRIO_DIMS], obs[..., self.cube_obs(i)]], axis=-1)

    def one_cube_state(self, states: np.ndarray, i: int) -> np.ndarray:
        """Planned states [..., state_dim] as a one-cube world's [..., 7]: effector, gripper, cube `i`."""
        states = np.asarray(states)
        return np.concatenate([states[..., :4], states[..., self.cube_dims(i)]], axis=-1)

    def nearest_cube(self, obs: np.ndarray, i: int) -> np.ndarray:
        """[...]: for observations [..., obs_dim], the cube nearest cube `i` (other than it)."""
        cubes = self.cube_positions(obs)
        gap = np.linalg.norm(cubes - cubes[..., i: i + 1, :], axis=-1)
        gap[..., i] = np.inf
        return gap.argmin(axis=-1)

    def pair_obs(self, obs: np.ndarray, i: int, j: np.ndarray) -> np.ndarray:
        """Observations [..., obs_dim] as a two-cube world's [..., 37]: the arm's proprioception, cube `i`,
        then cube `j` [...] (per observation: its nearest neighbour, `nearest_cube`). What a cube-wise
        controller that also sees the cube it might knock is given."""
        obs = np.asarray(obs)
        blocks = obs[..., PROPRIO_DIMS:].reshape(obs.shape[:-1] + (self.cubes, CUBE_DIMS))
        other = np.take_along_axis(blocks, np.asarray(j)[..., None, None], axis=-2)[..., 0, :]
        return np.concatenate([obs[..., :PROPRIO_DIMS], obs[..., self.cube_obs(i)], other], axis=-1)

    def pair_state(self, states: np.ndarray, i: int, j: np.ndarray) -> np.ndarray:
        """Planned states [..., state_dim] as a two-cube world's [..., 10]: effector, gripper, cube `i`,
        cube `j` [...]."""
        states = np.asarray(states)
        other = np.take_along_axis(self.state_cubes(states), np.asarray(j)[..., None, None], axis=-2)[..., 0, :]
        return np.concatenate([states[..., :4], states[..., self.cube_dims(i)], other.astype(states.dtype)], axis=-1)

    def cube_view(self, obs: np.ndarray, states: np.ndarray | None, i: int,
                  cubes: int) -> tuple[np.ndarray, np.ndarray | None]:
        """(observation, planned state) of this world as a `cubes`-cube controller working on cube `i`
        sees them: cube-single's (the arm and cube `i`) or cube-double's (and the cube nearest cube `i`
        in `obs`, held where `states` has it); None for the state when `states` is None (training data)."""
        if cubes == 1:
            return self.one_cube_obs(obs, i), None if states is None else self.one_cube_state(states, i)
        if cubes == 2:
            j = self.nearest_cube(obs, i)
            return self.pair_obs(obs, i, j), None if states is None else self.pair_state(states, i, j)
        raise ValueError(f"a cube-wise controller sees one or two cubes, not {cubes}")

    def active_cubes(self, plan: np.ndarray, shift: float = 0.03, carried: float = 0.005) -> np.ndarray:
        """[T]: at each frame of a plan [T, state_dim], the cube the arm works on: the one it carries (the
        fastest cube moving over `carried` metres to the next frame: a cube on its last centimetres down
        is still in the gripper), else the next one to move (from that frame on, the first to get `shift`
        away from where it is at that frame), else the last one that did, else the one nearest the
        effector. A cube jostled by less than `shift` (the one under a cube that is lifted off it) is not
        the one the arm works on."""
        plan = np.asarray(plan, dtype=np.float64)
        cubes = self.state_cubes(plan)                                                       # [T, n, 3]
        t = len(plan)
        step = np.linalg.norm(np.diff(cubes, axis=0), axis=-1)                               # [T - 1, n]
        active = np.full(t, -1)
        for k in range(t):
            if k < t - 1 and step[k].max() > carried:
                active[k] = int(step[k].argmax())
                continue
            away = np.linalg.norm(cubes[k:] - cubes[k], axis=-1) > shift                    # [T - k, n]
            first = np.where(away.any(axis=0), away.argmax(axis=0), t)
            if first.min() < t:
                active[k] = int(first.argmin())
            elif k > 0:
                active[k] = active[k - 1]
        nearest = int(np.linalg.norm(cubes[0] - plan[0, :3], axis=-1).argmin())
        return np.where(active < 0, nearest, active)

    def make_env(self, **kwargs):
        """A fresh real OGBench env of this world (MuJoCo, headless). Gymnasium's passive checker is off:
        OGBench's float64 bounds trip its float32 warning on every first reset."""
        return make_env(self.env_id, disable_env_checker=True, **kwargs)


def quiet_reset(env, **kwargs):
    """`env.reset(**kwargs)` without the float32-bounds warning OGBench's manipulation envs raise as they
    rebuild their spaces on reset."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return env.reset(**kwargs)


def state_positions(states: np.ndarray) -> np.ndarray:
    """The effector's and the cubes' positions of planned states [..., D] ([..., D - 1]: the gripper's
    opening, at `STATE_GRIP`, left out): what moves in space, on one scale."""
    states = np.asarray(states)
    return np.concatenate([states[..., :STATE_GRIP], states[..., STATE_GRIP + 1:]], axis=-1)


def world_xyz(scaled: np.ndarray) -> np.ndarray:
    """Observation positions back to world metres."""
    return np.asarray(scaled, dtype=np.float64) / XYZ_SCALE + XYZ_CENTER


def load_cube_world(name: str) -> CubeWorld:
    """The cube world `name` (cube-single, cube-double, cube-triple or cube-quadruple)."""
    if name not in _COUNTS:
        raise UserError(f"unknown env {name!r}; choose one of: {', '.join(CUBE_ENVS)}")
    return CubeWorld(name, _COUNTS[name])
