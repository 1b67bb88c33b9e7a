"""Parking envs: collisions per curriculum phase, success rules per layout, determinism, API checks."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import parking
from parking.env import REWARD_COMPONENTS, SCENARIO_KEYS, ParkingEnv
from parking.layouts import adjacent_slots, build_geometry
from parking.metrics import ParkingEpisodeMetrics

THROTTLE = np.array([1.0, 0.0, -1.0, -1.0], dtype=np.float32)  # full throttle, straight, no brake, forward
REVERSE = np.array([1.0, 0.0, -1.0, 1.0], dtype=np.float32)


def _drive(env: gym.Env, action: np.ndarray, max_steps: int = 100) -> list[dict]:
    infos = []
    for _ in range(max_steps):
        _, _, terminated, truncated, info = env.step(action)
        infos.append(info)
        if terminated or truncated:
            break
    return infos


def _cruise(env: gym.Env, speed: float, max_steps: int = 120) -> list[dict]:
    """Straight ahead at about ``speed`` m/s (bang-bang throttle)."""
    infos = []
    for _ in range(max_steps):
        throttle = 0.3 if env.unwrapped.sim.speed < speed else -1.0
        _, _, terminated, truncated, info = env.step(np.array([throttle, 0.0, -1.0, -1.0], dtype=np.float32))
        infos.append(info)
        if terminated or truncated:
            break
    return infos


# ------------------------------------------------------------------------------------------- collisions
def _into_west_wall(phase: int) -> list[dict]:
    env = gym.make("parking/Perpendicular-v0", phase=phase)
    env.reset(seed=0, options={"ego_pose": (12.0, 12.5, math.pi), "npv_slots": []})
    return _drive(env, THROTTLE, 60)


def test_wall_collision_terminates_in_phase_3() -> None:
    infos = _into_west_wall(3)
    last = infos[-1]
    assert last["termination_reason"] == "collision" and last["collision"] and not last["success"]
    assert last["reward_components"]["collision"] == -1.0
    assert sum(i["step_collision"] for i in infos) == 1  # the terminal step is the first contact
    x = last["min_lidar_distance_m"]  # centre-to-wall distance at contact: half the car length, ~no overlap
    assert 2.45 - 0.26 <= x <= 2.45 + 0.01  # at most one tick (v*dt = 25 cm) of overshoot


def test_spawn_descriptors_reach_the_episode_row() -> None:
    """Facing the west wall from x = 4 m: the front bumper (half length 2.45 m) is 1.55 m from it."""
    env = gym.make("parking/Perpendicular-v0")
    _, info = env.reset(seed=0, options={"ego_pose": (4.0, 25.0, math.pi), "npv_slots": [20, 21],
                                         "target_index": 0})
    target = env.unwrapped.target
    assert info["n_npvs"] == 2
    assert info["start_distance_m"] == pytest.approx(math.hypot(4.0 - target.cx, 25.0 - target.cy))
    assert info["start_clearance_m"] == pytest.approx(4.0 - 2.45, abs=1e-6)
    metrics = ParkingEpisodeMetrics()
    for step_info in _drive(env, THROTTLE, 60):
        metrics.update(step_info, 0.0)
    row = metrics.finish()
    assert row["collision"] and all(row[k] == info[k] for k in SCENARIO_KEYS)
    _, info = env.reset(seed=0, options={"ego_pose": (12.0, 25.0, math.pi), "npv_slots": []})
    assert info["start_clearance_m"] == env.unwrapped.lidar.range_m  # nothing within the 5 m lidar


def _side_on_into_the_car_in_slot_7(target_index: int) -> dict:
    env = gym.make("parking/Perpendicular-v0")
    slot = build_geometry("perpendicular").slots[7]
    env.reset(seed=1, options={"npv_slots": [7], "target_index": target_index,
                               "ego_pose": (slot.cx - 9.0, slot.cy, 0.0)})
    return _drive(env, THROTTLE, 60)[-1]


def test_the_first_contact_says_what_it_was_with() -> None:
    assert adjacent_slots("perpendicular", 7) == {6, 8}  # south row: the wall is behind it
    assert adjacent_slots("perpendicular", 20) == {19, 21, 34, 35, 36}  # a middle row's back-to-back row too
    assert _into_west_wall(3)[-1]["collision_object"] == "wall"
    assert _side_on_into_the_car_in_slot_7(8)["collision_object"] == "adjacent_car"
    last = _side_on_into_the_car_in_slot_7(30)
    assert last["collision"] and last["collision_object"] == "parked_car"
    metrics = ParkingEpisodeMetrics()
    metrics.update(last, 0.0)
    assert metrics.finish()["collision_object"] == "parked_car"


def test_wall_collision_does_not_terminate_in_phase_1_or_2() -> None:
    for phase, penalty in ((1, 0.0), (2, -0.1)):
        infos = _into_west_wall(phase)
        hits = [i for i in infos if i["step_collision"]]
        assert len(infos) == 60 and len(hits) > 5, "kept pushing into the wall without the episode ending"
        assert all(i["reward_components"]["collision"] == penalty for i in hits)
        # The solver holds the car at the wall: it does not sink in (pymunk-facts.md: <= one tick).
        assert min(i["min_lidar_m"] for i in infos) > 2.45 - 0.26


def test_a_phase_override_makes_phase_2_contacts_terminal() -> None:
    env = gym.make("parking/Perpendicular-v0", phase=2,
                   overrides={"phases.2.collision_terminal": True, "phases.2.collision_penalty": 1.0})
    env.reset(seed=0, options={"ego_pose": (12.0, 12.5, math.pi), "npv_slots": []})
    last = _drive(env, THROTTLE, 60)[-1]
    assert last["termination_reason"] == "collision" and last["reward_components"]["collision"] == -1.0
    assert env.unwrapped.config.phases[2] == parking.config.THESIS_PHASES[2]  # phase 3 untouched
    for key in ("phases.4.collision_terminal", "phases.2.penalty", "phases.x.npvs"):
        with pytest.raises(ValueError, match=r"phases\.<1-3>\.<collision_penalty\|collision_terminal"):
            ParkingEnv(overrides={key: True})


def test_charging_the_dense_rest_makes_an_early_crash_cost_the_whole_remaining_episode() -> None:
    env = gym.make("parking/Perpendicular-v0", overrides={"reward.charge_dense_after_failure": True})
    env.reset(seed=0, options={"ego_pose": (12.0, 12.5, math.pi), "npv_slots": []})
    infos = _drive(env, THROTTLE, 60)
    last = infos[-1]
    assert last["termination_reason"] == "collision"
    c = last["reward_components"]
    rest = 240 - len(infos)  # Table 4.11 timeout: 240 decisions
    assert c["collision"] == pytest.approx(-1.0 + (c["distance"] + c["heading"]) * rest)
    assert c["collision"] < -1.0 - 0.01 * rest


def test_clearance_penalty_grows_as_the_bumper_nears_the_wall_and_is_off_by_default() -> None:
    env = gym.make("parking/Perpendicular-v0", overrides={"reward.clearance_weight": 0.1})
    env.reset(seed=0, options={"ego_pose": (12.0, 12.5, math.pi), "npv_slots": []})
    infos = _cruise(env, 1.0)
    assert infos[-1]["termination_reason"] == "collision"
    for i in infos:
        if 2.45 < i["min_lidar_m"] < 4.0:  # wall ahead in range, no contact: clearance = centre-to-wall - half length
            assert i["clearance_m"] == pytest.approx(i["min_lidar_m"] - 2.45, abs=1e-9)
        expected = -0.1 * min(max(1.0 - i["clearance_m"] / 1.0, 0.0), 1.0)
        assert i["reward_components"]["clearance"] == pytest.approx(expected)
    penalties = [i["reward_components"]["clearance"] for i in infos]
    assert penalties[0] == 0.0 and penalties[-1] == -0.1
    warned = [p for p in penalties if p < 0]
    assert len(warned) >= 3 and warned == sorted(warned, reverse=True)  # before the contact, and growing
    plain = gym.make("parking/Perpendicular-v0")
    plain.reset(seed=0, options={"ego_pose": (12.0, 12.5, math.pi), "npv_slots": []})
    assert all(i["reward_components"]["clearance"] == 0.0 for i in _cruise(plain, 1.0))


@pytest.mark.parametrize("action", [THROTTLE, REVERSE], ids=["forward", "reverse"])
def test_no_tunnelling_through_a_parked_car_at_top_speed(action: np.ndarray) -> None:
    env = gym.make("parking/Perpendicular-v0", phase=1)
    geom = build_geometry("perpendicular")
    slot = geom.slots[7]  # south row, NPV nose-in; ego comes from the aisle side-on to the NPV's side
    yaw = 0.0 if action is THROTTLE else math.pi
    env.reset(seed=1, options={"npv_slots": [7], "target_index": 30,
                               "ego_pose": (slot.cx - 9.0, slot.cy, yaw), "ego_speed": 5.0 * math.cos(yaw)})
    infos = _drive(env, action, 40)
    assert any(i["step_collision"] for i in infos)
    x = env.unwrapped.sim.pose[0]
    assert x < slot.cx - 0.965 - 2.45 + 0.26  # stopped at the NPV's near side, did not pass through it


# ---------------------------------------------------------------------------------------------- success
def test_scripted_nose_in_parking_is_success_perpendicular() -> None:
    env = gym.make("parking/Perpendicular-v0")
    slot = build_geometry("perpendicular").slots[5]  # south row, nose-in heading -90°
    env.reset(seed=2, options={"target_index": 5, "npv_slots": [4, 6],
                               "ego_pose": (slot.cx, slot.cy + 10.0, slot.yaw)})
    infos = _cruise(env, 2.0)
    last = infos[-1]
    assert last["success"] and last["termination_reason"] == "success" and not last["collision"]
    assert last["collision_object"] == ""
    assert last["reward_components"]["goal"] == 15.0
    assert last["reward_components"]["alignment"] == pytest.approx(10.0, abs=1e-6)
    assert last["final_alignment_error_deg"] < 1e-6
    assert last["path_length_m"] == pytest.approx(10.0, abs=0.4)


def _parallel_pass(angle_deg: float) -> list[dict]:
    """Drive slowly on a straight line through the parallel target's centre at ``angle_deg`` to its axis."""
    env = gym.make("parking/Parallel-v0")
    slot = build_geometry("parallel").slots[1]
    a = math.radians(angle_deg)
    env.reset(seed=3, options={"npv_slots": [2],
                               "ego_pose": (slot.cx - 7.0 * math.cos(a), slot.cy - 7.0 * math.sin(a), a)})
    return _cruise(env, 1.0)


def test_parallel_success_needs_alignment_below_6_degrees() -> None:
    ok = _parallel_pass(0.0)
    assert ok[-1]["success"] and ok[-1]["termination_reason"] == "success"
    bad = _parallel_pass(12.0)
    assert any(i["in_slot"] for i in bad), "the 12° pass went through the slot (so the rule was tested)"
    assert not any(i.get("success", False) for i in bad)
    assert all(i["reward_components"]["goal"] == 0.0 for i in bad)


def test_skewed_misaligned_arrival_ends_without_goal_reward() -> None:
    geom = build_geometry("skewed")
    slot = geom.slots[20]

    def arrive(err_deg: float) -> dict:
        env = gym.make("parking/Skewed-v0")
        yaw = slot.yaw + math.radians(err_deg)
        # Placed just short of the slot centre, creeping in: arrival is checked every physics tick.
        start = (slot.cx - 0.3 * math.cos(yaw), slot.cy - 0.3 * math.sin(yaw), yaw)
        env.reset(seed=4, options={"target_index": 20, "npv_slots": [], "ego_pose": start, "ego_speed": 0.5})
        return _drive(env, np.array([-1.0, 0.0, -1.0, -1.0], dtype=np.float32), 5)[-1]

    good, bad = arrive(3.0), arrive(11.0)
    assert good["success"] and good["reward_components"]["goal"] == 15.0
    assert bad["termination_reason"] == "misaligned_arrival" and not bad["success"]
    assert bad["reward_components"]["goal"] == 0.0 and bad["reward_components"]["alignment"] > 0.0


def test_parallel_far_side_is_terminal_and_forward_pass_is_rewarded() -> None:
    env = gym.make("parking/Parallel-v0", phase=1)
    env.reset(seed=5, options={"ego_pose": (12.0, 9.5, 0.0)})  # left side, heading to +x
    infos = _cruise(env, 3.0, 200)
    last = infos[-1]
    assert last["termination_reason"] == "far_side" and last["reward_components"]["far_side"] == -1.0
    passed = sum(i["reward_components"]["forward_pass"] for i in infos)
    assert passed == pytest.approx(0.1 * 6.0 / 1.0, rel=1e-6)  # 6 m zone, 0.1 per 1 m (v_max * 0.2 s)


# ------------------------------------------------------------------------------------------ determinism
def _rollout(seed: int, n: int = 80) -> tuple[np.ndarray, list[float]]:
    env = gym.make("parking/Perpendicular-v0", phase=2)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    traj, rewards = [obs], []
    for _ in range(n):
        obs, r, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        traj.append(obs)
        rewards.append(r)
        if terminated or truncated:
            obs, _ = env.reset()
            traj.append(obs)
    return np.array(traj), rewards


def test_same_seed_same_trajectory() -> None:
    a, ra = _rollout(11)
    b, rb = _rollout(11)
    c, _ = _rollout(12)
    assert np.array_equal(a, b) and ra == rb
    assert not np.array_equal(a[:1], c[:1])


def test_reset_seed_draws_different_scenarios_and_never_overlaps() -> None:
    for layout, env_id in parking.ENV_IDS.items():
        env = gym.make(env_id)
        targets = set()
        for seed in range(25):
            env.reset(seed=seed)
            u = env.unwrapped
            targets.add(u.scenario.target_index)
            assert not u.sim.query_overlaps(), f"{layout} seed {seed}: spawned overlapping an obstacle"
            lo, hi = u.rules.npv_range
            assert lo <= len(u.scenario.npv_slots) <= hi
        assert len(targets) > (1 if layout != "parallel" else 0)


def _start_distances(overrides: dict | None = None) -> list[float]:
    env = ParkingEnv(phase=1, overrides=overrides or {})
    out = []
    for seed in range(40):
        env.reset(seed=seed)
        target, (x, y, _) = env.geometry.slots[env.scenario.target_index], env.scenario.ego_pose
        assert not env.sim.query_overlaps()
        out.append(math.hypot(x - target.cx, y - target.cy))
    return out


def test_a_start_distance_phase_spawns_near_the_target_and_the_default_anywhere() -> None:
    assert max(_start_distances({"phases.1.max_start_distance_m": 8.0})) <= 8.0
    assert max(_start_distances()) > 20.0  # §4.2.1: anywhere in the 50 x 50 m drivable area
    with pytest.raises(ValueError, match="perpendicular layout only"):
        ParkingEnv(layout="skewed", overrides={"phases.1.max_start_distance_m": 8.0})
    with pytest.raises(ValueError, match="must be positive"):
        ParkingEnv(overrides={"phases.1.max_start_distance_m": 0.0})


# ------------------------------------------------------------------------------------------- API checks
@pytest.mark.parametrize("env_id", list(parking.ENV_IDS.values()))
def test_check_env_passes(env_id: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(gym.make(env_id).unwrapped)
        sb3_check_env(gym.make(env_id).unwrapped, warn=True)


@pytest.mark.parametrize("mode,size", [("thesis", 340), ("ego_frame", 350)])
def test_observation_and_action_spaces(mode: str, size: int) -> None:
    env = gym.make("parking/Perpendicular-v0", observation_mode=mode)
    assert env.observation_space.shape == (size,)  # Table 4.12: 5 x (61 + 7) = 340
    assert env.action_space.shape == (4,)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    for _ in range(10):
        obs, _, _, _, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert set(info["reward_components"]) == set(REWARD_COMPONENTS)
        assert -0.1 <= info["reward_components"]["distance"] <= 0.0
        assert -0.1 <= info["reward_components"]["heading"] <= 0.0
    assert gym.make("parking/Perpendicular-v0", n_rays=36).observation_space.shape == (5 * 43,)


@pytest.mark.parametrize("layout", ["perpendicular", "parallel"])
def test_lot_pose_option_appends_the_ego_pose_in_the_lot(layout: str) -> None:
    env = parking.make_env(layout, observation_mode="ego_frame", overrides={"obs.lot_pose": True})
    assert env.observation_space.shape == (5 * 74,)
    obs, _ = env.reset(seed=3)
    for _ in range(5):
        obs, *_ = env.step(np.array([0.6, 0.4, -1.0, -1.0], dtype=np.float32))
    x, y, yaw = env.unwrapped.sim.pose
    g = env.unwrapped.geometry
    latest = obs.reshape(5, 74)[-1]
    expected = [2 * x / g.width_m - 1, 2 * y / g.height_m - 1, np.cos(yaw), np.sin(yaw)]
    np.testing.assert_allclose(latest[-4:], expected, atol=1e-6)
    assert not np.allclose(obs.reshape(5, 74)[0, -4:], latest[-4:])  # the car moved between frames


def test_near_target_option_appends_the_ego_frame_offset_at_fine_scale() -> None:
    env = parking.make_env("perpendicular", observation_mode="ego_frame", overrides={"obs.near_target_m": 2.0})
    assert env.observation_space.shape == (5 * 72,)
    base, resolved = env.unwrapped, 0
    for seed in range(20):  # some starts lie within 2 m of the target on one axis, most do not
        obs, _ = env.reset(seed=seed)
        x, y, yaw = base.sim.pose
        dx, dy = base.target.cx - x, base.target.cy - y
        lon, lat = np.cos(yaw) * dx + np.sin(yaw) * dy, -np.sin(yaw) * dx + np.cos(yaw) * dy
        latest = obs.reshape(5, 72)[-1]
        np.testing.assert_allclose(latest[-2:], np.clip([lon / 2.0, lat / 2.0], -1, 1), atol=1e-6)
        np.testing.assert_allclose(latest[61:63], [lon / 50.0, lat / 50.0], atol=1e-6)  # the coarse copy
        resolved += bool((np.abs(latest[-2:]) < 1).any())
    assert resolved >= 3
    with pytest.raises(ValueError, match="near_target_m must be >= 0"):
        parking.make_env("perpendicular", overrides={"obs.near_target_m": -1.0})


def test_bad_layout_and_config_are_refused_with_the_valid_options() -> None:
    with pytest.raises(ValueError, match="perpendicular, skewed, parallel"):
        ParkingEnv(layout="diagonal")
    with pytest.raises(ValueError, match="valid options: 1, 2, 3"):
        gym.make("parking/Perpendicular-v0", phase=4)
    with pytest.raises(ValueError, match="thesis, ego_frame"):
        gym.make("parking/Skewed-v0", observation_mode="camera")
    with pytest.raises(ValueError, match="valid options: .*n_rays"):
        ParkingEnv(overrides={"lidar.n_beams": 10})
    with pytest.raises(ValueError, match="tunnelling"):
        ParkingEnv(overrides={"vehicle.max_speed_mps": 12.0})
    with pytest.raises(ValueError, match="perpendicular"):
        parking.make_env("garage")
    with pytest.raises(ValueError, match="conflicts with config.layout"):
        gym.make("parking/Perpendicular-v0", config=parking.ParkingEnvConfig(layout="skewed"))
    env = ParkingEnv()
    with pytest.raises(ValueError, match="valid options: 1, 2, 3"):
        env.set_phase(0)


def test_default_make_is_the_evaluation_condition_and_set_phase_applies_on_reset() -> None:
    env = gym.make("parking/Perpendicular-v0")
    u = env.unwrapped
    assert u.phase == 3 and u.config.current_phase.collision_terminal
    counts = [env.reset(seed=s)[1]["n_npvs"] for s in range(10)]
    assert max(counts) > 0
    u.set_phase(1)
    assert u.phase == 3 and u.get_phase() == 1  # takes effect at the next reset
    _, info = env.reset(seed=0)
    assert info["phase"] == 1 and info["n_npvs"] == 0 and u.phase == 1
