"""The parking brake assist: it stops the car short of a wall, lets it drive away, and keeps out of a clean entry."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from parking.brake_assist import BrakeAssist
from parking.errors import ParkingConfigError
from parking.layouts import build_geometry
from parking.metrics import ParkingEpisodeMetrics

THROTTLE = np.array([1.0, 0.0, -1.0, -1.0], dtype=np.float32)
REVERSE = np.array([1.0, 0.0, -1.0, 1.0], dtype=np.float32)
ASSIST = {"assist.enabled": True}
HALF_LENGTH = 2.45  # the 4.90 m ego (§4.2.1)


def test_the_gap_is_the_distance_between_facing_sides_and_negative_on_overlap() -> None:
    assist = BrakeAssist(4.90, 1.93, 0.1)
    assist.set_obstacles(np.array([[[10.0, -1.0], [12.0, -1.0], [12.0, 1.0], [10.0, 1.0]]]))
    poses = np.array([[10.0 - HALF_LENGTH - 0.3, 0.0, 0.0],  # bumper 0.3 m short of the box
                      [10.0 - HALF_LENGTH + 0.2, 0.0, 0.0],  # 0.2 m into it
                      [11.0, -1.0 - 0.965 - 0.5, math.pi]])  # alongside, 0.5 m to its side, facing back
    assert assist.gaps(poses)[:, 0] == pytest.approx([0.3, -0.2, 0.5])


def _towards_west_wall(overrides: dict) -> tuple[gym.Env, list[dict]]:
    env = gym.make("parking/Perpendicular-v0", overrides=overrides)
    env.reset(seed=0, options={"ego_pose": (12.0, 12.5, math.pi), "npv_slots": []})
    infos = []
    for _ in range(40):
        _, _, terminated, truncated, info = env.step(THROTTLE)
        infos.append(info)
        if terminated or truncated:
            break
    return env, infos


def test_full_throttle_at_a_wall_stops_short_of_it_instead_of_colliding() -> None:
    _, plain = _towards_west_wall({})
    assert plain[-1]["termination_reason"] == "collision"  # the unassisted car hits it
    env, infos = _towards_west_wall(ASSIST)
    assert not any(i["step_collision"] for i in infos) and len(infos) == 40
    assert infos[-1]["speed_mps"] == 0.0
    braked = [i["assist_brake"] for i in infos]
    assert not braked[0] and all(braked[-5:])  # it lets the car creep while it can still stop, then holds it
    gap = infos[-1]["min_lidar_m"] - HALF_LENGTH  # the wall is dead ahead: the nearest ray meets the bumper
    assert 0.1 - 1e-6 <= gap < 0.1 + 2.78 * 0.2 + 0.1  # at least the margin, within one decision's travel more
    x0 = env.unwrapped.sim.pose[0]
    _, _, _, _, info = env.step(REVERSE)  # backing away is never braked
    assert not info["assist_brake"] and env.unwrapped.sim.pose[0] > x0


def test_each_braked_decision_is_charged_the_brake_penalty() -> None:
    _, infos = _towards_west_wall({**ASSIST, "assist.brake_penalty": 0.1})
    charged = [i["reward_components"]["assist"] for i in infos]
    assert charged == [-0.1 if i["assist_brake"] else 0.0 for i in infos] and sum(charged) < -0.5
    _, free = _towards_west_wall(ASSIST)
    assert all(i["reward_components"]["assist"] == 0.0 for i in free)


def test_a_straight_entry_between_two_parked_cars_is_not_braked() -> None:
    env = gym.make("parking/Perpendicular-v0", overrides=ASSIST)
    slot = build_geometry("perpendicular").slots[20]  # a double row, facing +y; slot 35 behind it is free
    # Parked in 19 and 21, 0.57 m from the ego's sides: inside the margin's reach only if the entry were skewed.
    env.reset(seed=2, options={"target_index": 20, "npv_slots": [19, 21],
                               "ego_pose": (slot.cx, slot.cy - 10.0, slot.yaw)})
    infos = []
    for _ in range(120):
        throttle = 0.3 if env.unwrapped.sim.speed < 2.0 else -1.0
        _, _, terminated, _, info = env.step(np.array([throttle, 0.0, -1.0, -1.0], dtype=np.float32))
        infos.append(info)
        if terminated:
            break
    assert infos[-1]["success"] and infos[-1]["assist_brakes"] == 0


def test_the_assist_is_off_by_default_and_an_impossible_margin_is_refused() -> None:
    _, plain = _towards_west_wall({})
    assert not any(i["assist_brake"] for i in plain) and plain[-1]["assist_brakes"] == 0
    with pytest.raises(ParkingConfigError, match="assist.margin_m"):
        gym.make("parking/Perpendicular-v0", overrides={**ASSIST, "assist.margin_m": 0.3})
    with pytest.raises(ParkingConfigError, match="assist.brake_penalty"):
        gym.make("parking/Perpendicular-v0", overrides={**ASSIST, "assist.brake_penalty": -0.1})


def test_the_hold_observation_counts_the_decisions_held_in_a_row() -> None:
    env = gym.make("parking/Perpendicular-v0", overrides={**ASSIST, "obs.assist_hold": True})
    obs, _ = env.reset(seed=0, options={"ego_pose": (12.0, 12.5, math.pi), "npv_slots": []})
    assert obs.shape == (342,) and list(obs[-2:]) == [0.0, 0.0]
    held = 0
    for _ in range(40):
        obs, _, _, _, info = env.step(THROTTLE)
        held = held + 1 if info["assist_brake"] else 0
        assert obs[-2:] == pytest.approx([float(held > 0), min(held / 25, 1.0)])
        assert env.observation_space.contains(obs)
    assert held > 20  # pushing on at the wall: held, frames frozen, only the hold inputs move
    obs, _, _, _, info = env.step(REVERSE)
    assert not info["assist_brake"] and list(obs[-2:]) == [0.0, 0.0]


@pytest.mark.parametrize("overrides, message", [
    ({"obs.assist_hold": True}, "obs.assist_hold observes the brake assist: it needs assist.enabled"),
    ({**ASSIST, "obs.assist_hold": True, "obs.assist_hold_scale": 0}, "obs.assist_hold_scale must be >= 1"),
])
def test_a_hold_observation_without_the_assist_or_scale_is_refused(overrides, message) -> None:
    with pytest.raises(ParkingConfigError, match=message):
        gym.make("parking/Perpendicular-v0", overrides=overrides)


FULL_LEFT = np.array([1.0, 1.0, -1.0, -1.0], dtype=np.float32)
STEER = {**ASSIST, "assist.steer_fallback": True}


def _along_west_wall(overrides: dict, steps: int = 15) -> tuple[gym.Env, list[dict]]:
    """Facing north, the left side 0.3 m from the west wall, full throttle at full left lock: into the wall."""
    env = gym.make("parking/Perpendicular-v0", overrides=overrides)
    env.reset(seed=0, options={"ego_pose": (0.965 + 0.3, 12.5, math.pi / 2), "npv_slots": []})
    infos = []
    for _ in range(steps):
        infos.append(env.step(FULL_LEFT)[-1])
    return env, infos


def test_the_steer_fallback_drives_on_along_a_wall_where_braking_would_hold_the_car() -> None:
    held_env, held = _along_west_wall(ASSIST)
    assert all(i["assist_brake"] for i in held[-10:]) and held[-1]["speed_mps"] == 0.0
    assert held_env.unwrapped.sim.pose[1] < 13.5  # stopped within a metre
    env, infos = _along_west_wall(STEER)
    steered = [i["assist_steer"] for i in infos]
    assert not any(i["assist_brake"] or i["step_collision"] for i in infos) and sum(steered) >= 10
    x, y, yaw = env.unwrapped.sim.pose
    assert y > 20.0 and abs(yaw - math.pi / 2) < 0.1  # driven on straight up the wall ...
    assert x - 0.5 * 1.93 >= 0.1 - 1e-6  # ... keeping the margin from it
    metrics = ParkingEpisodeMetrics()
    for info in infos:
        metrics.update(info, 0.0)
    row = metrics.finish()
    assert row["assist_steers"] == sum(steered) and row["assist_brakes"] == 0


def test_a_steered_decision_is_charged_as_a_braked_one() -> None:
    _, infos = _along_west_wall({**STEER, "assist.brake_penalty": 0.1})
    charged = [i["reward_components"]["assist"] for i in infos]
    assert charged == [-0.1 if i["assist_steer"] else 0.0 for i in infos] and min(charged) == -0.1


def test_with_no_safe_steering_the_fallback_still_brakes_short_of_the_wall() -> None:
    _, infos = _towards_west_wall(STEER)
    assert not any(i["step_collision"] for i in infos) and len(infos) == 40
    assert all(i["assist_brake"] for i in infos[-5:]) and infos[-1]["speed_mps"] == 0.0


def test_a_steer_fallback_without_the_assist_is_refused() -> None:
    with pytest.raises(ParkingConfigError, match="assist.steer_fallback .* needs assist.enabled"):
        gym.make("parking/Perpendicular-v0", overrides={"assist.steer_fallback": True})


def test_random_full_throttle_driving_in_full_lots_never_touches_anything_with_the_steer_fallback() -> None:
    """A braked decision stops on the arc the last decision was checked on, not on a new steering: with the
    new one (as the braking assist alone does) these drives touched a car or wall in 5 of the 30 episodes."""
    env = gym.make("parking/Perpendicular-v0", overrides={**STEER, "phases.3.npv_range": [15, 20]})
    rng = np.random.default_rng(0)
    contacts = steered = 0
    for episode in range(30):
        env.reset(seed=episode)
        for t in range(240):
            if t % 3 == 0:  # a new random command every three decisions, always at full throttle
                action = rng.uniform(-1.0, 1.0, 4).astype(np.float32)
                action[0] = 1.0
            _, _, terminated, truncated, info = env.step(action)
            contacts += info["step_collision"]
            steered += info["assist_steer"]
            if terminated or truncated:
                break
    assert contacts == 0 and steered > 100
