"""Parking with SB3: SubprocVecEnv, curriculum switching through env_method, episode metrics."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

import parking
from parking.curriculum import Curriculum, CurriculumCallback
from parking.env import REWARD_COMPONENTS
from parking.metrics import ParkingEpisodeMetrics


def test_subproc_vec_env_with_two_envs_steps_and_switches_phase() -> None:
    venv = SubprocVecEnv([parking.env_fn("perpendicular", phase=2), parking.env_fn("parking/Skewed-v0")])
    try:
        venv.seed(7)
        obs = venv.reset()
        assert obs.shape == (2, 340) and obs.dtype == np.float32
        actions = np.random.default_rng(0).uniform(-1, 1, (30, 2, 4)).astype(np.float32)
        for a in actions:
            obs, rewards, dones, infos = venv.step(a)
            assert rewards.shape == (2,) and all("reward_components" in i for i in infos)
        assert venv.env_method("get_phase") == [2, 3]
        venv.env_method("set_phase", 1)
        assert venv.env_method("get_phase") == [1, 1]
        venv.reset()
        assert venv.get_attr("phase") == [1, 1]
    finally:
        venv.close()


def test_curriculum_switches_on_windowed_success_rate() -> None:
    cur = Curriculum(success_threshold=0.8, window=10)
    assert cur.phase == 1 and cur.current.collision_penalty == 0.0 and not cur.current.npvs
    for _ in range(9):
        assert not cur.record(True)  # window not yet full
    assert cur.record(True)  # 10/10 >= 0.8
    assert cur.phase == 2 and cur.history[-1].from_phase == 1 and cur.history[-1].success_rate == 1.0
    for _ in range(10):
        cur.record(False)
    for _ in range(7):
        assert not cur.record(True)  # 7/10 < 0.8: stays in phase 2
    assert cur.phase == 2
    assert cur.record(True)  # 8/10
    assert cur.phase == 3 and cur.is_final and cur.current.collision_terminal
    assert not any(cur.record(True) for _ in range(20))  # no phase after the last
    with pytest.raises(ValueError, match="valid options: 1, 2, 3"):
        cur.set_phase(4)


class _FakeLogger:
    def __init__(self) -> None:
        self.records: dict[str, float] = {}

    def record(self, key: str, value: float) -> None:
        self.records[key] = value


def test_curriculum_callback_drives_env_phase() -> None:
    venv = DummyVecEnv([parking.env_fn("perpendicular")])
    cb = CurriculumCallback(Curriculum(success_threshold=1.0, window=2), verbose=0)

    class _Model:
        def get_env(self) -> DummyVecEnv:
            return venv

        logger = _FakeLogger()
        num_timesteps = 0

    cb.init_callback(_Model())  # type: ignore[arg-type]
    cb.on_training_start({}, {})
    assert venv.env_method("get_phase") == [1]  # the callback starts the envs in its curriculum's phase
    done = np.array([True])
    for _ in range(2):
        cb.update_locals({"infos": [{"is_success": True, "phase": 1}], "dones": done})
        cb.on_step()
    assert cb.curriculum.phase == 2 and venv.env_method("get_phase") == [2]
    cb.update_locals({"infos": [{"is_success": True, "phase": 1}], "dones": done})  # stale phase-1 episode
    cb.on_step()
    assert cb.curriculum.success_rate == 0.0  # not counted for phase 2
    venv.close()


def test_episode_metrics_row_from_a_real_episode() -> None:
    env = gym.make("parking/Perpendicular-v0", phase=2)
    m = ParkingEpisodeMetrics()
    env.reset(seed=0, options={"ego_pose": (12.0, 12.5, math.pi), "npv_slots": []})
    m.reset()
    total = 0.0
    actions = [[1.0, 0.0, -1.0, -1.0]] * 20 + [[1.0, 0.0, -1.0, 1.0]] * 3 + [[0.0, 0.0, 1.0, -1.0]] * 300
    for a in actions:
        _, r, terminated, truncated, info = env.step(np.array(a, dtype=np.float32))
        m.update(info, r)
        total += r
        if terminated or truncated:
            break
    row = m.finish()
    assert tuple(row) == m.columns
    assert row["timeout"] and not row["success"] and row["collision"]
    assert row["episode_length_steps"] == 240 and row["episode_length_s"] == pytest.approx(48.0)
    assert row["gear_changes"] == 2  # forward -> reverse -> forward
    assert row["return"] == pytest.approx(total)
    assert row["reward_collision"] == pytest.approx(-0.1 * row["collision_steps"])
    assert row["collision_steps"] >= 1
    assert 9.0 < row["path_length_m"] < 12.0  # 12 m from the wall at the start, stopped at it
    assert row["min_lidar_distance_m"] < 2.5
    for name in REWARD_COMPONENTS:
        assert f"reward_{name}" in row
    # Rebuilt from per-step keys when the final info is missing (an external time limit cut the episode).
    m2 = ParkingEpisodeMetrics()
    m2.update({"reward_components": {"distance": -0.05}, "step_collision": True, "step_path_m": 0.5,
               "min_lidar_m": 3.0, "reverse": True, "alignment_error_deg": 4.0, "distance_to_target_m": 2.0}, -0.05)
    row2 = m2.finish()
    assert row2["timeout"] and row2["collision"] and row2["path_length_m"] == 0.5
    assert row2["final_alignment_error_deg"] == 4.0
    with pytest.raises(ValueError, match="unknown reward components"):
        m2.update({"reward_components": {"speeding": 1.0}}, 0.0)
