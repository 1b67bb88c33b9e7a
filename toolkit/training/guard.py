"""Keep a long training run going when the simulator fails inside one episode."""

from __future__ import annotations

import logging
from typing import Any

import gymnasium as gym

from toolkit.spaces import EpisodeOverError

logger = logging.getLogger(__name__)


class SimulatorErrorGuard(gym.Wrapper):
    """Turns a simulator error (``RuntimeError``, e.g. the highway's ``SimulationError``) into a truncated
    episode with ``info["simulator_error"]``, so the vectorised env resets and training goes on.

    Bad configuration or a bad action (``ValueError``, hence ``ToolkitError``), a step after the episode ended
    (``EpisodeOverError``) and interrupts still propagate.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.errors = 0
        self._last_obs: Any = None

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self._last_obs = obs
        return obs, info

    def step(self, action: Any):
        try:
            obs, reward, terminated, truncated, info = self.env.step(action)
        except EpisodeOverError:  # a caller's bug, not the simulator's: loud
            raise
        except RuntimeError as exc:
            self.errors += 1
            logger.warning("simulator error, episode truncated (%d so far): %s", self.errors, exc)
            return self._last_obs, 0.0, False, True, {"simulator_error": f"{type(exc).__name__}: {exc}"}
        self._last_obs = obs
        return obs, reward, terminated, truncated, info
