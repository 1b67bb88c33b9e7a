"""Both envs refuse bad actions before they touch the simulator, and refuse to step past an episode's end."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from parking.env import ParkingEnv
from toolkit.highway import LowLevelAction, Maneuver
from toolkit.highway.env import HighwayEnv
from toolkit.spaces import EpisodeOverError, check_action

# A short scripted highway scenario: one slow leader 60 m ahead (no warm-up, no random traffic).
HIGHWAY_RESET = {"seed": 7, "options": {"ego_s": 100.0, "ego_lane": 0, "ego_speed": 30.0,
                                        "npvs": [{"offset": 60.0, "lane": 0, "speed": 20.0}]}}
# Steering and throttle both matter, so a NaN steering that leaked into the simulation would show.
PARKING_ACTION = np.array([0.6, 0.4, -1.0, -1.0], dtype=np.float32)

NAN, INF = float("nan"), float("inf")
BAD_DISCRETE = {
    "shape_2x2": np.zeros((2, 2), dtype=np.int64),
    "shape_1x4": np.zeros((1, 4), dtype=np.int64),
    "shape_1": np.array([1]),  # nothing passes shape (1,): SB3's predict on one observation gives shape ()
    "float": 1.5,
    "whole_float": 1.0,  # a float is never an index, even a whole one
    "float_array": np.array(1.0),
    "string": "1",
    "bool": True,
    "none": None,
    "nan": NAN,
    "+inf": INF,
    "-inf": -INF,
    "above_range": 3,
    "below_range": -1,
    "numpy_above_range": np.int64(3),
}
BAD_BOX = {
    "shape_2x2": np.zeros((2, 2), dtype=np.float32),
    "shape_1x4": np.zeros((1, 4), dtype=np.float32),
    "three_values": np.zeros(3, dtype=np.float32),
    "complex": np.zeros(4, dtype=np.complex128),
    "object": np.array([0.5, 0.0, -1.0, -1.0], dtype=object),
    "bool": np.array([True, False, False, False]),
    "string": "abcd",
    "ragged": [[0.5, 0.0], [-1.0]],
    "nan_steering": np.array([0.6, NAN, -1.0, -1.0], dtype=np.float32),
    "+inf_throttle": np.array([INF, 0.4, -1.0, -1.0], dtype=np.float32),
    "-inf_brake": [0.6, 0.4, -INF, -1.0],
}


@pytest.fixture
def highway():
    """One highway env per test (libsumo runs one simulation per process), closed afterwards."""
    envs = []

    def make(**overrides):
        env = HighwayEnv(**overrides)
        envs.append(env)
        return env

    yield make
    for env in envs:
        env.close()


def _refused(env, action) -> str:
    with pytest.raises(ValueError) as caught:
        env.step(action)
    message = str(caught.value)
    assert " ".join(repr(action).split()) in message and str(env.action_space) in message, message
    return message


# --------------------------------------------------------------------------------------- the shared check
@pytest.mark.parametrize("action", [1, np.int64(1), np.int32(1), np.array(1), Maneuver.OVERTAKE],
                         ids=["int", "int64", "int32", "0-d array", "IntEnum"])
def test_discrete_accepts_ints_numpy_integer_scalars_and_0d_arrays(action) -> None:
    value = check_action(spaces.Discrete(3), action)
    assert value == 1 and type(value) is int


def test_box_accepts_out_of_bounds_finite_values_and_keeps_them_exact() -> None:
    box = spaces.Box(-1.0, 1.0, (4,), np.float32)
    got = check_action(box, [5.0, 0.1, -7, 0.0])  # a Gaussian policy's sample: the env clamps it
    assert got.tolist() == [5.0, 0.1, -7.0, 0.0]
    f32 = np.array([0.3, 0.1, -1.0, 0.7], dtype=np.float32)
    assert check_action(box, f32).tolist() == f32.tolist()  # the same numbers the env read before the check


def test_sb3_predict_and_vec_env_actions_pass(highway) -> None:
    """What SB3 hands the env: ``model.predict`` on one observation (the evaluation's SB3Policy) gives a
    0-d int64 array, a VecEnv passes numpy int64 scalars and resets at every episode end."""
    env = highway(episode_duration=2.0)  # 2 decisions per episode
    obs, _ = env.reset(**HIGHWAY_RESET)
    action, _ = PPO("MlpPolicy", env, n_steps=8, batch_size=8, seed=0, device="cpu").predict(obs)
    assert isinstance(action, np.ndarray) and action.shape == ()
    env.step(action)
    env.close()
    venv = DummyVecEnv([lambda: highway(episode_duration=2.0)])
    venv.reset()
    dones = [venv.step(np.array([Maneuver.KEEP_LANE]))[2][0] for _ in range(5)]
    venv.close()
    assert dones == [False, True, False, True, False]


# ------------------------------------------------------------------------------------------------ highway
_NO_BAD_CALL = object()  # not None: None is one of the bad actions


def _highway_steps(env, bad=_NO_BAD_CALL) -> list[tuple]:
    """Two KEEP_LANE decisions from HIGHWAY_RESET, with ``bad`` refused between them."""
    out = []
    env.reset(**HIGHWAY_RESET)
    for k in range(2):
        if k == 1 and bad is not _NO_BAD_CALL:
            _refused(env, bad)
        obs, reward, terminated, truncated, info = env.step(Maneuver.KEEP_LANE)
        out.append((obs, reward, terminated, truncated, info["time"], info["speed"], info["decision_changed"]))
    return out


@pytest.mark.parametrize("name", list(BAD_DISCRETE))
def test_highway_refuses_a_bad_action_and_steps_on_as_if_never_called(highway, name) -> None:
    env = highway()
    # The twin is the same env reseeded (one libsumo simulation per process): same seed, same trajectory.
    reference = _highway_steps(env)
    got = _highway_steps(env, BAD_DISCRETE[name])
    for (obs, *rest), (obs_ref, *rest_ref) in zip(got, reference, strict=True):
        assert np.array_equal(obs, obs_ref) and rest == rest_ref


def test_highway_out_of_range_message_says_the_range(highway) -> None:
    env = highway()
    env.reset(**HIGHWAY_RESET)
    assert "outside [0, 2]" in _refused(env, 3)


def test_highway_step_after_truncated_raises_until_reset(highway) -> None:
    env = highway(episode_duration=2.0)
    env.reset(**HIGHWAY_RESET)
    assert not env.step(Maneuver.KEEP_LANE)[3]
    assert env.step(Maneuver.KEEP_LANE)[3]
    for _ in range(2):  # and stays refused
        with pytest.raises(EpisodeOverError, match=r"call reset\(\)"):
            env.step(Maneuver.KEEP_LANE)
    env.reset(**HIGHWAY_RESET)
    assert env.step(Maneuver.KEEP_LANE)[4]["time"] == pytest.approx(1.0)


def test_highway_step_after_terminated_raises_until_reset(highway) -> None:
    env = highway(actions="low-level")
    options = {"ego_s": 100.0, "ego_lane": 1, "ego_speed": 32.0,
               "npvs": [{"offset": 40.0, "lane": 1, "speed": 12.0}]}  # test_highway_env's rear-end collision
    env.reset(seed=4, options=options)
    for _ in range(20):
        _, _, terminated, truncated, _ = env.step(LowLevelAction.FASTER)
        if terminated or truncated:
            break
    assert terminated and not truncated
    with pytest.raises(RuntimeError, match=r"call reset\(\)"):
        env.step(LowLevelAction.IDLE)
    env.reset(seed=4, options=options)
    assert env.step(LowLevelAction.IDLE)[4]["time"] == pytest.approx(1.0)


# ------------------------------------------------------------------------------------------------ parking
def _parking_env(**overrides) -> ParkingEnv:
    env = ParkingEnv("perpendicular", overrides=overrides)
    env.reset(seed=3)
    return env


@pytest.mark.parametrize("name", list(BAD_BOX))
def test_parking_refuses_a_bad_action_and_steps_on_as_if_never_called(name) -> None:
    env, twin = _parking_env(), _parking_env()
    env.step(PARKING_ACTION)
    twin.step(PARKING_ACTION)
    pose = env.sim.pose
    _refused(env, BAD_BOX[name])
    assert env.sim.pose == pose  # the simulator was not touched
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(PARKING_ACTION)
        obs_t, reward_t, terminated_t, truncated_t, info_t = twin.step(PARKING_ACTION)
        assert np.array_equal(obs, obs_t) and reward == reward_t and env.sim.pose == twin.sim.pose
        assert (terminated, truncated, info["speed_mps"]) == (terminated_t, truncated_t, info_t["speed_mps"])
        assert math.isfinite(info["speed_mps"])


def test_parking_clamps_out_of_bounds_finite_actions_as_before() -> None:
    env, twin = _parking_env(), _parking_env()
    obs = env.step(np.array([3.0, 0.4, -5.0, -2.0], dtype=np.float32))[0]
    assert np.array_equal(obs, twin.step(np.array([1.0, 0.4, -1.0, -1.0], dtype=np.float32))[0])


def test_parking_step_after_truncated_raises_until_reset() -> None:
    env = _parking_env(**{"sim.max_episode_steps": 2})
    assert not env.step(PARKING_ACTION)[3]
    assert env.step(PARKING_ACTION)[3]
    with pytest.raises(EpisodeOverError, match=r"call reset\(\)"):
        env.step(PARKING_ACTION)
    env.reset(seed=3)
    assert not env.step(PARKING_ACTION)[3]


def test_parking_step_after_terminated_raises_until_reset() -> None:
    env = ParkingEnv("perpendicular", phase=3)
    into_wall = {"ego_pose": (12.0, 12.5, math.pi), "npv_slots": []}  # test_parking_env's west-wall crash
    env.reset(seed=0, options=into_wall)
    throttle = np.array([1.0, 0.0, -1.0, -1.0], dtype=np.float32)
    for _ in range(60):
        _, _, terminated, truncated, info = env.step(throttle)
        if terminated or truncated:
            break
    assert terminated and info["termination_reason"] == "collision"
    with pytest.raises(RuntimeError, match=r"call reset\(\)"):
        env.step(throttle)
    env.reset(seed=0, options=into_wall)
    assert not env.step(throttle)[2]


def test_parking_vec_env_resets_at_the_end_without_an_error() -> None:
    venv = DummyVecEnv([lambda: ParkingEnv("perpendicular", overrides={"sim.max_episode_steps": 2})])
    venv.reset()
    dones = [venv.step(PARKING_ACTION[None])[2][0] for _ in range(5)]
    assert dones == [False, True, False, True, False]
