"""Rendering: RGB frames show the scene, GIF and trajectory plot are written."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import imageio.v3 as iio
import numpy as np

from parking.render import plot_trajectory, record_episode


def test_rgb_frame_shows_target_ego_and_npvs() -> None:
    env = gym.make("parking/Parallel-v0", render_mode="rgb_array")
    env.reset(seed=0, options={"npv_slots": [0, 2]})
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[1] > frame.shape[0]  # 38 x 16 m: wider than tall
    colors = {tuple(c) for c in frame.reshape(-1, 3)[::7]}
    assert (220, 40, 40) in colors  # target outline
    assert (60, 110, 200) in colors  # NPVs
    assert (40, 190, 90) in colors  # ego
    plain = gym.make("parking/Parallel-v0")
    plain.reset(seed=0)
    assert plain.render() is None  # no render_mode: no frame


def test_gif_and_trajectory_plot_are_written(tmp_path: Path) -> None:
    env = gym.make("parking/Perpendicular-v0", phase=1, render_mode="rgb_array")
    rng = np.random.default_rng(0)

    def policy(obs: np.ndarray) -> np.ndarray:
        return np.array([0.5, rng.uniform(-1, 1), -1.0, -1.0], dtype=np.float32)

    env = gym.wrappers.TimeLimit(env, max_episode_steps=12)
    info = record_episode(env, policy, tmp_path / "ep.gif", seed=1)
    assert "reward_components" in info and "termination_reason" not in info  # cut by the TimeLimit
    frames = iio.imread(tmp_path / "ep.gif", index=None)
    assert frames.shape[0] == 13  # reset frame + 12 steps
    fig = plot_trajectory(env, tmp_path / "traj.png")
    assert (tmp_path / "traj.png").stat().st_size > 10_000
    assert len(fig.axes[0].lines) >= 11  # one segment per step (+ start marker)
