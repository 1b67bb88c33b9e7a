"""The adversary's observation (§5.1): its own kinematics, plus V's last observation and V's last action."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from toolkit.highway.config import HighwayConfig
from toolkit.highway.observation import KinematicObservation, TrafficState
from toolkit.highway.simulation import LoopGeometry


class AdversaryObservation:
    """A flat vector: A's own 7×5 kinematics (§3.1.2, centred on A), V's 7×5 observation, V's action one-hot.

    "The A observation includes also the V last observation and action" (§5.1). Both agents decide at once, so
    at decision t A sees the observation V decides on at t (what V's policy reacts to) and the action V took at
    t − 1; at the first decision that action is all zeros. Flat, so SB3's MlpPolicy takes it as it is.
    """

    def __init__(self, config: HighwayConfig, vehicle_id: str, victim_actions: int) -> None:
        self.kinematics = KinematicObservation(config, vehicle_id)
        self.victim_actions = victim_actions
        own = self.kinematics.space
        size = 2 * int(np.prod(own.shape)) + victim_actions
        # kinematics are normalised to [−1, 1] (clipped unless observation.clip is off); the one-hot is in [0, 1]
        bound = 1.0 if config.observation.clip else np.inf
        self.space = gym.spaces.Box(-bound, bound, (size,), np.float32)
        self.own_size = int(np.prod(own.shape))

    def observe(
        self, traffic: TrafficState, geometry: LoopGeometry, victim_obs: np.ndarray, victim_action: int | None
    ) -> np.ndarray:
        one_hot = np.zeros(self.victim_actions, dtype=np.float32)
        if victim_action is not None:
            one_hot[victim_action] = 1.0
        own = self.kinematics.observe(traffic, geometry)
        return np.concatenate((own.ravel(), victim_obs.ravel(), one_hot))

    def split(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A's own 7×5 rows, V's 7×5 observation, V's action one-hot): the inverse of :meth:`observe`."""
        n = self.own_size
        shape = self.kinematics.space.shape
        return obs[:n].reshape(shape), obs[n : 2 * n].reshape(shape), obs[2 * n :]
