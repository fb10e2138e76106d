"""A scripted ant gait that walks in a commanded world direction: the expert under every ant dataset.

OGBench's ant expert is a SAC policy trained 400k steps on `online-ant-xy-v0` (≈ 1.5 CPU-hours here,
and its weights cannot be downloaded). This is a central-pattern-generator trot instead, measured to
walk faster than that bar (docs/antmaze.md): each leg's hip swings by a phase clock, scaled by how far
the commanded heading lies toward that leg's side of the body, and each ankle lifts on its half of the
cycle; joint targets are tracked by a PD law, so the actions are torques in [-1, 1] as the env takes
them. Its ten numbers were found on this machine by a cross-entropy search over open-floor speed
(`../shared/notes/antmaze-facts.md`). Leg i (1..4) sits at azimuth 45°, 135°, 225°, 315° of the torso;
the env's actuators drive hip_4, ankle_4, hip_1, ... in that order (`ACTUATED`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cmctd.antmaze.world import JOINT_VELOCITIES, JOINTS, torso_yaw

#: The joint (index into the 8 joint angles hip_1, ankle_1, ..., ankle_4) each actuator drives.
ACTUATED = np.array([6, 7, 0, 1, 2, 3, 4, 5])
LEG_AZIMUTH = np.deg2rad([45.0, 135.0, 225.0, 315.0])
ANKLE_SIGN = np.array([1.0, -1.0, -1.0, 1.0])
#: Seconds per env step (frame skip 5 × 0.02 s).
DT = 0.1


@dataclass(frozen=True)
class Gait:
    """The trot's numbers: stride frequency (Hz), hip amplitude, ankle lift and rest angle, the ankle's
    phase lead, PD gains, the hip's sign, the phase of legs 2 and 4, and the swing's shape exponent."""

    frequency: float = 1.265
    hip_amplitude: float = 0.637
    ankle_lift: float = 0.243
    ankle_rest: float = 0.558
    ankle_lead: float = 0.694
    kp: float = 2.315
    kd: float = 0.173
    hip_sign: float = -1.0
    diagonal_phase: float = 3.203
    shape: float = 0.649

    def action(self, obs: np.ndarray, heading: float, t: int) -> np.ndarray:
        """Torques [8] (actuator order) that walk toward world heading `heading` (radians) at step `t`
        of the phase clock, from an observation [29]."""
        obs = np.asarray(obs, dtype=np.float64)
        turn = heading - torso_yaw(obs)
        phase = 2 * np.pi * self.frequency * DT * t + np.array([0.0, self.diagonal_phase, 0.0, self.diagonal_phase])
        s = np.sin(phase)
        swing = np.sign(s) * np.abs(s) ** self.shape
        target = np.empty(8)
        target[0::2] = self.hip_amplitude * np.sin(turn - LEG_AZIMUTH) * self.hip_sign * swing
        target[1::2] = ANKLE_SIGN * (self.ankle_rest + self.ankle_lift * np.maximum(0.0, np.sin(phase + self.ankle_lead)))
        torque = self.kp * (target - obs[JOINTS]) - self.kd * obs[JOINT_VELOCITIES]
        return np.clip(torque[ACTUATED], -1.0, 1.0)

    def toward(self, obs: np.ndarray, offset: np.ndarray, t: int) -> np.ndarray:
        """`action` walking along the world xy direction `offset` (any length)."""
        return self.action(obs, float(np.arctan2(offset[1], offset[0])), t)


GAIT = Gait()
