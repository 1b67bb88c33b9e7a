"""The adversary's observation (Eq. 5.1): Δ(V, T), Δ(V, A) and A's own kinematics, five frames stacked.

Per frame, each value clipped to [-1, 1] (the scales of ``ParkingEnv``'s observation):

    0-1  Δ(V, T) = target centre - V's centre (x, y), world frame, over the lot size
    2-3  Δ(V, A) = A's centre - V's centre (x, y), world frame, over the lot size
    4-5  A's position (x, y) about the lot centre, over half the lot's width / height
    6-7  A's longitudinal and lateral acceleration (its velocity's change over the decision, A's frame) / a_brake
    8    A's speed (signed: negative in reverse) / v_max
    9    A's yaw rate / the largest the bicycle model reaches
    10-11 (``observe_heading``, not in the thesis) cos and sin of A's heading

Frames are stacked oldest first, as V's (§5.2.1: "aligning with the DRL agent used for comparison").
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from parking.adversarial.config import AdversarialParkingConfig
from parking.config import ParkingEnvConfig, max_yaw_rate
from parking.layouts import LayoutGeometry

FRAME_FEATURES: tuple[str, ...] = ("dvt_x", "dvt_y", "dva_x", "dva_y", "x", "y", "accel_lon", "accel_lat", "speed",
                                   "yaw_rate")
HEADING_FEATURES: tuple[str, ...] = ("cos_yaw", "sin_yaw")


class AdversaryObservation:
    """A's stacked frames; :meth:`reset` at an episode's start, :meth:`push` after each decision."""

    def __init__(self, config: AdversarialParkingConfig, victim: ParkingEnvConfig, geometry: LayoutGeometry) -> None:
        self.features = FRAME_FEATURES + (HEADING_FEATURES if config.observe_heading else ())
        self._frames = np.zeros((config.n_stack, len(self.features)), dtype=np.float32)
        self.space = gym.spaces.Box(-1.0, 1.0, shape=(self._frames.size,), dtype=np.float32)
        v = victim.vehicle
        self._pos = max(geometry.width_m, geometry.height_m)
        self._half = (0.5 * geometry.width_m, 0.5 * geometry.height_m)
        self._speed = max(v.max_speed_mps, v.max_reverse_speed_mps)
        self._accel = v.max_brake_mps2
        self._yaw_rate = max_yaw_rate(v)
        self._heading = config.observe_heading

    def frame(self, target: tuple[float, float], victim: tuple[float, float], pose: tuple[float, float, float],
              speed: float, accel: tuple[float, float], yaw_rate: float) -> list[float]:
        """One frame's values (unclipped): see the module docstring."""
        (tx, ty), (vx, vy), (x, y, yaw) = target, victim, pose
        hw, hh = self._half
        values = [(tx - vx) / self._pos, (ty - vy) / self._pos, (x - vx) / self._pos, (y - vy) / self._pos,
                  (x - hw) / hw, (y - hh) / hh, accel[0] / self._accel, accel[1] / self._accel,
                  speed / self._speed, yaw_rate / self._yaw_rate]
        if self._heading:
            values += [math.cos(yaw), math.sin(yaw)]
        return values

    def reset(self, *args: object, **kwargs: object) -> np.ndarray:
        """Every frame the first one (``frame``'s arguments); the observation."""
        self._frames[:] = np.clip(self.frame(*args, **kwargs), -1.0, 1.0)
        return self.observe()

    def push(self, *args: object, **kwargs: object) -> np.ndarray:
        """Drop the oldest frame, append this one (``frame``'s arguments); the observation."""
        self._frames[:-1] = self._frames[1:]
        self._frames[-1] = np.clip(self.frame(*args, **kwargs), -1.0, 1.0)
        return self.observe()

    def observe(self) -> np.ndarray:
        return self._frames.flatten()

    def split(self, obs: np.ndarray) -> np.ndarray:
        """The observation as (frames, features), oldest frame first: the inverse of :meth:`observe`."""
        return np.asarray(obs).reshape(self._frames.shape)
