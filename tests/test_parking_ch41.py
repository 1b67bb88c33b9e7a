"""§4.1's Unity scenes on the pymunk simulator (parking.scenes): the garage and the random obstacles."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
from gymnasium.utils.env_checker import check_env

import parking
from parking.errors import ParkingConfigError
from parking.garage import GarageConfig, garage_geometry
from parking.geometry import points_in_rect, polygons_overlap, rect_corners
from parking.obstacles import OBSTACLE_LEVELS, ObstacleFieldConfig, target_zone
from parking.scenes import SCENE_REWARD_COMPONENTS, SceneEnv, scene_config
from toolkit.cli import main
from toolkit.experiments.parking import ParkingRun, render_scene_table


def test_garage_has_ten_walled_lots_of_the_stated_size_and_one_open_per_episode() -> None:
    geom = garage_geometry(GarageConfig())
    assert len(geom.slots) == 10
    assert all((s.length, s.width) == (5.3, 3.5) for s in geom.slots)  # §4.1.1: 5.3 x 3.5 m
    x0, y0, x1, y1 = geom.drivable[0]
    assert (x1 - x0, y1 - y0) == pytest.approx((20.0, 8.0))  # §4.1.1: the 20 x 8 m corridor
    env = SceneEnv("garage")
    for seed in range(10):
        _, info = env.reset(seed=seed)
        doors = env.npv_polygons
        assert len(doors) == 9
        open_lot = info["target_index"]
        # every door closes a lot other than the target's, each a different one
        eps = 1e-9  # a door's corners lie on its lot's outline
        closed = {next(s.index for s in geom.slots
                       if points_in_rect(d, s.cx, s.cy, s.yaw, s.length + eps, s.width + eps)) for d in doors}
        assert closed == set(range(10)) - {open_lot}


def _drive(env: SceneEnv, motor: float, steps: int) -> tuple[bool, bool, dict]:
    collided = False
    info: dict = {}
    terminated = False
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(np.array([motor, 0.0, 0.0], dtype=np.float32))
        collided |= info["step_collision"]
        if terminated or truncated:
            break
    return collided, terminated, info


def test_driving_into_a_closed_lot_hits_its_door_and_into_the_open_lot_parks() -> None:
    env = SceneEnv("garage")  # stage 2: collisions terminal
    north = env.geometry.slots[7]
    corridor_y = 0.5 * (env.geometry.drivable[0][1] + env.geometry.drivable[0][3])
    env.reset(seed=0, options={"target_index": 2, "ego_pose": (north.cx, corridor_y, 0.5 * math.pi)})
    collided, terminated, info = _drive(env, 1.0, 30)
    assert collided and terminated and info["termination_reason"] == "collision"
    assert info["collision_object"] == "door" and info["reward_components"]["collision"] == -10.0

    soft = SceneEnv("garage", phase=1)  # stage 1: a contact costs -1 and the episode goes on
    soft.reset(seed=0, options={"ego_pose": (north.cx, corridor_y, 0.5 * math.pi)})
    collided, terminated, info = _drive(soft, 1.0, 10)
    assert collided and not terminated and info["reward_components"]["collision"] == -1.0

    south = env.geometry.slots[2]
    env.reset(seed=0, options={"target_index": 2, "ego_pose": (south.cx, corridor_y, -0.5 * math.pi)})
    collided, terminated, info = _drive(env, 0.5, 40)
    assert not collided and info["termination_reason"] == "success"
    assert info["reward_components"]["goal"] == 1.0 and info["reward_components"]["alignment"] > 0.99


def test_a_crash_can_carry_the_dense_reward_left_to_the_timeout() -> None:
    """reward.charge_dense_after_crash: the terminal collision also charges the crash decision's dense reward for
    every decision left, so crashing early is never cheaper than waiting (off: Eq. (4.4) as printed)."""
    literal = SceneEnv("garage")
    charged = SceneEnv("garage", overrides={"reward.charge_dense_after_crash": True})
    north = literal.geometry.slots[7]
    corridor_y = 0.5 * (literal.geometry.drivable[0][1] + literal.geometry.drivable[0][3])
    for env in (literal, charged):
        env.reset(seed=0, options={"target_index": 2, "ego_pose": (north.cx, corridor_y, 0.5 * math.pi)})
    (_, _, a), (_, _, b) = _drive(literal, 1.0, 30), _drive(charged, 1.0, 30)
    assert a["termination_reason"] == b["termination_reason"] == "collision"
    ra, rb = a["reward_components"], b["reward_components"]
    assert ra["distance"] == rb["distance"] < 0 and ra["collision"] == -10.0  # the same crash, the same decision
    left = charged.config.sim.max_episode_steps - charged._steps
    assert left > 0 and rb["collision"] == pytest.approx(-10.0 + (rb["distance"] + rb["heading"]) * left)


def test_stage_one_always_opens_the_training_lot() -> None:
    env = SceneEnv("garage", phase=1)
    assert {env.reset(seed=s)[1]["target_index"] for s in range(8)} == {GarageConfig().training_lot}
    final = SceneEnv("garage")
    assert len({final.reset(seed=s)[1]["target_index"] for s in range(40)}) > 5


@pytest.mark.parametrize("scene", ["garage", "obstacles"])
def test_a_seed_reproduces_the_start_the_target_and_the_obstacles(scene: str) -> None:
    a, b = SceneEnv(scene), SceneEnv(scene)
    for seed in (0, 7):
        obs_a, info_a = a.reset(seed=seed)
        obs_b, info_b = b.reset(seed=seed)
        assert a.scenario.ego_pose == b.scenario.ego_pose and info_a["target_xy"] == info_b["target_xy"]
        np.testing.assert_array_equal(a.npv_polygons, b.npv_polygons)
        np.testing.assert_array_equal(obs_a, obs_b)
    a.reset(seed=1)
    assert a.scenario.ego_pose != b.scenario.ego_pose


@pytest.mark.parametrize("level", sorted(OBSTACLE_LEVELS))
def test_each_level_places_its_obstacles_clear_of_the_start_and_the_target(level: int) -> None:
    env = SceneEnv("obstacles", level=level)
    field = ObstacleFieldConfig()
    v = env.config.vehicle
    assert env.get_phase() == len(env.config.phases)  # the level itself, the test conditions
    for seed in range(15):
        _, info = env.reset(seed=seed)
        boxes = env.npv_polygons
        assert len(boxes) == level == info["n_npvs"]
        x, y, yaw = env.scenario.ego_pose
        start = rect_corners(x, y, yaw, v.length_m, v.width_m)
        assert not polygons_overlap(start, boxes).any()
        assert not polygons_overlap(target_zone(field, info["target_xy"], v), boxes).any()
        assert math.dist((x, y), info["target_xy"]) >= field.min_start_target_m
        if level:  # the first obstacle sits midway (Table 4.5, level 2)
            mid = np.add((x, y), info["target_xy"]) / 2
            assert min(math.dist(mid, b.mean(axis=0)) for b in boxes) < 1e-6


def test_the_curriculum_climbs_the_levels_up_to_the_chosen_one() -> None:
    assert [s.n_obstacles for s in scene_config("obstacles", 4).phases] == [0, 1, 3, 4]
    assert [s.n_obstacles for s in scene_config("obstacles").phases] == [0, 1, 3, 4, 5, 6]
    env = SceneEnv("obstacles", level=6, phase=3)
    _, info = env.reset(seed=0)
    assert info["n_npvs"] == 3


def test_eq_4_4_reward_terms_on_a_scripted_step() -> None:
    env = SceneEnv("garage")
    lot = env.geometry.slots[2]
    x, y, yaw = lot.cx + 3.0, lot.cy + 6.0, 0.0
    env.reset(seed=0, options={"target_index": 2, "ego_pose": (x, y, yaw)})
    _, reward, _, _, info = env.step(np.zeros(3, dtype=np.float32))  # standing still
    rc = info["reward_components"]
    assert set(rc) == set(SCENE_REWARD_COMPONENTS)
    d = 3.0 + 6.0  # Manhattan distance (§4.1.1)
    theta = math.atan2(-6.0, -3.0) - yaw
    assert rc["distance"] == pytest.approx(0.01 * -0.01 * d**2, abs=1e-9)
    assert rc["heading"] == pytest.approx(0.01 * -1.5 * (1 - math.cos(theta)) / (d + 1), abs=1e-9)
    assert rc["collision"] == rc["goal"] == rc["alignment"] == rc["low_speed"] == 0.0  # garage: no low-speed term
    assert reward == pytest.approx(sum(rc.values()))

    obstacles = SceneEnv("obstacles", level=0)
    obstacles.reset(seed=0)
    _, _, _, _, info = obstacles.step(np.zeros(3, dtype=np.float32))
    assert info["reward_components"]["low_speed"] == -0.01  # §4.1.1's low-speed penalty, standing still


def test_the_motor_is_signed_and_drives_both_ways() -> None:
    env = SceneEnv("obstacles", level=0)
    env.reset(seed=0, options={"ego_pose": (40.0, 40.0, 0.0)})
    _, _, _, _, info = env.step(np.array([-1.0, 0.0, 0.0], dtype=np.float32))
    assert info["reverse"] and info["speed_mps"] < 0 and env.sim.pose[0] < 40.0


@pytest.mark.parametrize(("env_id", "kwargs"), [("parking/Garage-v0", {}), ("parking/Garage-v0", {"phase": 1}),
                                                ("parking/Obstacles-v0", {"level": 6})])
def test_check_env_passes(env_id: str, kwargs: dict) -> None:
    env = gym.make(env_id, **kwargs)
    check_env(env.unwrapped, skip_render_check=False)
    assert env.unwrapped.action_space.shape == (3,)  # Table 4.1: throttle (motor), steering, brake


def test_bad_scene_settings_are_refused() -> None:
    with pytest.raises(ParkingConfigError, match="valid options: 0, 1, 3, 4, 5, 6"):
        scene_config("obstacles", 2)
    with pytest.raises(ParkingConfigError, match="garage has none"):
        scene_config("garage", 3)
    with pytest.raises(ParkingConfigError, match="unknown config key"):
        SceneEnv("garage", overrides={"reward.c4": 1.0})
    assert parking.SCENE_ENV_IDS["garage"] == ParkingRun(layout="garage").env_id


@pytest.mark.parametrize(("args", "message"), [
    (["--layout", "garage", "--level", "3"], "--level picks the obstacles scene's difficulty"),
    (["--layout", "obstacles", "--level", "2"], "unknown obstacle level 2"),
    (["--layout", "carpark"], "unknown layout 'carpark'"),
    (["--layout", "obstacles", "--one-lot"], "--one-lot trains the garage"),
    (["--layout", "perpendicular", "--observation", "camera"], "--observation camera is §4.1.1's subexperiment 2"),
])
def test_cli_bad_input_is_one_line_and_exit_2(args: list[str], message: str, capsys: pytest.CaptureFixture) -> None:
    assert main(["parking", *args, "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err


@pytest.mark.parametrize(("options", "thesis"), [
    ({"layout": "garage", "one_lot": True}, "| 50.0 |"),  # Table 4.3, subexperiment 1
    ({"layout": "garage", "one_lot": True, "observation_mode": "camera"}, "| 80.0 |"),  # subexperiment 2
    ({"layout": "garage", "observation_mode": "camera"}, "| — |"),  # the thesis's camera saw one lot only
    ({"layout": "garage"}, "| 94.0 |"),  # Table 4.3, subexperiment 3: ten lots through the curriculum
    ({"layout": "obstacles", "level": 4}, "| 98.2 |"),  # Table 4.8: trained and tested with 4 obstacles
    ({"layout": "obstacles"}, "| 97.8 |"),  # Table 4.10: the final level
    ({"layout": "obstacles", "level": 1}, "| — |"),  # the thesis tests no agent below 3 obstacles
])
def test_a_scene_agents_test_table_stands_beside_the_thesiss_number(options, thesis) -> None:
    run = ParkingRun(**options, eval_episodes=100)
    table = pd.DataFrame([{"metric": "success_pct", "level": "episodes", "layout_eval": run.layout, "mean": 12.0,
                           "ci_low": 7.0, "ci_high": 19.8}])
    assert render_scene_table(table, run).splitlines()[-1] == f"| {run.layout} | 12.0 [7.0, 19.8] {thesis}"
