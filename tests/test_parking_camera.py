"""§4.1.1's camera (subexperiment 2): the top-down image shows the scene where the simulator has it, and a CNN
policy trains on it through the usual command."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from parking.camera import EGO, EGO_FRONT, EGO_REAR, OBSTACLE, TARGET, CameraConfig, TopDownCamera
from parking.errors import ParkingConfigError
from parking.scenes import CAMERA_STATE, SceneEnv
from toolkit.cli import main
from toolkit.training.camera import CameraExtractor
from toolkit.training.trainer import load_model


def _pixel(env: SceneEnv, x: float, y: float) -> tuple[int, int]:
    assert env.camera is not None
    return env.camera.pixel_of(x, y)


def test_the_image_shows_the_open_lot_the_closed_doors_and_the_car_where_the_simulator_has_them() -> None:
    env = SceneEnv("garage", observation_mode="camera")
    corridor = env.geometry.drivable[0]
    start = (0.5 * (corridor[0] + corridor[2]), 0.5 * (corridor[1] + corridor[3]), 0.0)
    obs, info = env.reset(seed=0, options={"target_index": 3, "ego_pose": start})
    image = obs["image"]
    assert image.shape == (84, 84, 3) and image.dtype == np.uint8
    open_lot, closed = env.geometry.slots[3], env.geometry.slots[8]
    assert image[(*_pixel(env, open_lot.cx, open_lot.cy), TARGET)] == 255  # the target lot is green
    assert image[(*_pixel(env, open_lot.cx, open_lot.cy), OBSTACLE)] == 0  # and has no door
    assert image[..., TARGET].sum() // 255 == pytest.approx(  # its area, to a ring of edge pixels
        open_lot.length * open_lot.width / env.camera.metres_per_pixel ** 2, rel=0.15)
    door = env.npv_polygons[info["n_npvs"] - 1].mean(axis=0)  # the last closed lot's door
    assert image[(*_pixel(env, *door), OBSTACLE)] == 255
    assert not image[(*_pixel(env, closed.cx, closed.cy), TARGET)]
    x, y, yaw = env.sim.pose
    ahead, behind = 1.5, -1.5  # metres along the car from its centre: the front half bright, the rear half dim
    assert image[(*_pixel(env, x + ahead * math.cos(yaw), y + ahead * math.sin(yaw)), EGO)] == EGO_FRONT
    assert image[(*_pixel(env, x + behind * math.cos(yaw), y + behind * math.sin(yaw)), EGO)] == EGO_REAR
    assert image[(*_pixel(env, x, y + 3.0), EGO)] == 0  # beside the 1.9 m car


def test_the_car_moves_in_the_image_and_the_state_is_eq_4_2s_env_values() -> None:
    env = SceneEnv("garage", observation_mode="camera")
    corridor = env.geometry.drivable[0]
    obs, _ = env.reset(seed=1, options={"ego_pose": (corridor[0] + 3.0, 0.5 * (corridor[1] + corridor[3]), 0.0)})
    before = np.argwhere(obs["image"][..., EGO] == EGO_FRONT).mean(axis=0)
    for _ in range(10):
        obs, *_ = env.step(np.array([1.0, 0.0, -1.0], dtype=np.float32))  # full motor ahead, wheels straight
    after = np.argwhere(obs["image"][..., EGO] == EGO_FRONT).mean(axis=0)
    x, y, yaw = env.sim.pose
    moved = (after[1] - before[1]) * env.camera.metres_per_pixel
    assert abs(after[0] - before[0]) < 1.0 and moved == pytest.approx(x - (corridor[0] + 3.0), abs=0.5)
    state = obs["state"]
    assert state.shape == (CAMERA_STATE,) and state.dtype == np.float32
    size = max(env.geometry.width_m, env.geometry.height_m)
    assert state[:2] == pytest.approx([(env.target.cx - x) / size, (env.target.cy - y) / size], abs=1e-5)
    assert state[2] > 0.1 and abs(state[3]) < 0.05  # driving along +x
    assert state[4:6] == pytest.approx([math.cos(yaw), math.sin(yaw)], abs=1e-5)
    assert state[6:] == pytest.approx([math.cos(env.target.yaw), math.sin(env.target.yaw)], abs=1e-5)


@pytest.mark.parametrize("scene", ["garage", "obstacles"])
def test_check_env_passes_with_the_camera(scene: str) -> None:
    check_env(SceneEnv(scene, observation_mode="camera"), skip_render_check=True)


def test_obstacles_and_the_target_disc_are_drawn() -> None:
    env = SceneEnv("obstacles", observation_mode="camera")
    obs, _ = env.reset(seed=2)
    image = obs["image"]
    assert image[(*_pixel(env, env.target.cx, env.target.cy), TARGET)] == 255
    for box in env.npv_polygons:
        assert image[(*_pixel(env, *box.mean(axis=0)), OBSTACLE)] == 255


def test_a_camera_too_small_for_two_convolutions_is_refused() -> None:
    with pytest.raises(ParkingConfigError, match="camera.pixels must be an integer >= 16"):
        TopDownCamera(20.0, 20.0, CameraConfig(pixels=8))
    with pytest.raises(ParkingConfigError, match="camera.pixels"):
        SceneEnv("garage", observation_mode="camera", overrides={"camera.pixels": 10})


def test_toolkit_parking_trains_and_evaluates_a_cnn_policy_on_the_camera(tmp_path) -> None:
    out = tmp_path / "run"
    assert main(["parking", "--layout", "garage", "--one-lot", "--observation", "camera", "--timesteps", "256",
                 "--eval-episodes", "2", "--n-envs", "2", "--net", "16,16", "--ppo",
                 '{"rollout_steps": 128, "batch_size": 64}', "--out", str(out), "--no-progress"]) == 0
    model = load_model(out / "seed0" / "model.zip")
    extractor = model.policy.features_extractor
    assert isinstance(extractor, CameraExtractor)
    convs = [m for m in extractor.cnn if isinstance(m, torch.nn.Conv2d)]
    assert [(c.kernel_size, c.stride) for c in convs] == [((8, 8), (4, 4)), ((4, 4), (2, 2))]  # Table 4.1
    assert extractor.features_dim == 64 * 9 * 9 + CAMERA_STATE  # 84 -> 20 -> 9 pixels a side, then the state
    assert json.loads((out / "run.json").read_text())["observation"] == "camera"
    assert "2: camera" not in (out / "table.md").read_text() and "| 80.0 |" in (out / "table.md").read_text()
