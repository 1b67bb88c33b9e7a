import gymnasium as gym
import pytest

import toolkit.highway  # noqa: F401


@pytest.fixture
def make_highway():
    """Build highway envs that are closed after the test (libsumo allows one live simulation per process)."""
    envs = []

    def make(**kwargs):
        env = gym.make("toolkit/Highway-v0", **kwargs)
        envs.append(env)
        return env

    yield make
    for env in envs:
        env.close()
