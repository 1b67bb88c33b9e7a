"""Replay of failed training scenarios: a failed lot comes back, a solved or exhausted one does not, and
seeded resets are untouched."""

from __future__ import annotations

import numpy as np
import pytest

from parking import ParkingConfigError
from parking.config import ParkingEnvConfig
from parking.env import ParkingEnv
from parking.replay import FailedScenarioReplay

FULL_THROTTLE = np.array([1.0, 0.0, 0.0, -1.0], dtype=np.float32)


def make_env(probability: float, max_plays: int = 3) -> ParkingEnv:
    return ParkingEnv(config=ParkingEnvConfig().with_overrides(
        {"replay.failed_probability": probability, "replay.max_plays": max_plays}))


def crash(env: ParkingEnv) -> dict:
    """Full throttle, wheels straight: from these spawns the car hits a wall or a parked car."""
    while True:
        _obs, _r, terminated, truncated, info = env.step(FULL_THROTTLE)
        if terminated or truncated:
            assert info["termination_reason"] == "collision"
            return info


def test_a_failed_scenario_is_replayed_until_it_has_had_max_plays():
    env = make_env(1.0, max_plays=3)
    _obs, info = env.reset(seed=5)
    first = env.scenario
    assert info["replayed"] is False
    crash(env)
    for _ in range(2):  # plays 2 and 3: the same lot, target and start
        _obs, info = env.reset()
        assert info["replayed"] is True and env.scenario == first
        crash(env)
    _obs, info = env.reset()  # failed 3 times: dropped, a fresh lot
    assert info["replayed"] is False and env.scenario != first and len(env.replay) == 0


def test_a_solved_episode_is_not_queued():
    replay = FailedScenarioReplay(1.0, capacity=8, max_plays=3)
    replay.episode_seed(1)
    replay.record(success=True)
    assert len(replay) == 0
    seed = replay.episode_seed(None)
    replay.record(success=False)
    assert replay.episode_seed(None) == seed and replay.replayed


def test_seeded_resets_and_the_unseeded_sequence_are_reproducible():
    plain = ParkingEnv(config=ParkingEnvConfig())
    replaying = make_env(0.5)
    for seed in (3, 11):
        plain.reset(seed=seed)
        replaying.reset(seed=seed)
        assert replaying.scenario == plain.scenario  # an explicit seed plays that seed, replay or not

    def lots(env):
        env.reset(seed=7)
        out = []
        for _ in range(6):
            crash(env)
            env.reset()
            out.append(env.scenario)
        return out

    first = lots(replaying)
    assert lots(make_env(0.5)) == first


@pytest.mark.parametrize(("overrides", "message"), [
    ({"replay.failed_probability": 1.5}, "replay.failed_probability must be in [0, 1], got 1.5"),
    ({"replay.failed_probability": 0.25, "replay.max_plays": 1}, "replay.max_plays >= 2"),
])
def test_impossible_replay_settings_are_refused(overrides, message):
    with pytest.raises(ParkingConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        ParkingEnvConfig().with_overrides(overrides)
