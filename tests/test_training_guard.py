"""A simulator error inside a training episode ends that episode only."""

import gymnasium as gym
import numpy as np
import pytest

from toolkit.highway.simulation import SimulationError
from toolkit.training.guard import SimulatorErrorGuard


class FailsOnThirdStep(gym.Env):
    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        if self.t == 3:
            raise SimulationError("SUMO step failed: vehicle vanished")
        if action == 1:
            raise ValueError("bad config")
        return np.full(2, self.t / 10, np.float32), 1.0, False, False, {}


def test_simulator_error_truncates_the_episode_and_training_goes_on():
    env = SimulatorErrorGuard(FailsOnThirdStep())
    env.reset(seed=0)
    env.step(0)
    obs, _, _, _, _ = env.step(0)
    obs_err, reward, terminated, truncated, info = env.step(0)
    assert truncated and not terminated and reward == 0.0
    assert "vehicle vanished" in info["simulator_error"]
    assert np.array_equal(obs_err, obs)  # the last good observation
    assert env.errors == 1
    env.reset()
    assert env.step(0)[1] == 1.0  # the next episode runs normally


def test_configuration_errors_are_not_swallowed():
    env = SimulatorErrorGuard(FailsOnThirdStep())
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(1)
