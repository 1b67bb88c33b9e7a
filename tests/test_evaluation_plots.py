"""PNG bar charts and training curves, and the training-curve loaders (SB3 monitor, TensorBoard)."""

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
from matplotlib.image import imread

from toolkit.errors import ToolkitError
from toolkit.evaluation import aggregate
from toolkit.evaluation.curves import load_monitor_csv, load_tensorboard_scalars
from toolkit.evaluation.plots import plot_metric_bars, plot_training_curves


def _is_png(path, min_pixels=200):
    image = imread(path)
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and min(image.shape[:2]) >= min_pixels


def _episodes(n=20):
    rng = np.random.default_rng(0)
    styles = np.repeat(["comfort", "standard", "aggressive"], n)
    return pd.DataFrame(
        {
            "style": styles,
            "training_seed": np.tile([0, 1], len(styles) // 2),
            "episode_length_s": rng.uniform(40, 60, len(styles)),
            "collided": rng.random(len(styles)) < 0.2,
            "avg_speed_mps": rng.normal(30, 2, len(styles)),
            "avg_decel_mps2": rng.normal(-4, 0.5, len(styles)),
        }
    )


def test_metric_bars_png(tmp_path):
    table = aggregate(_episodes(), by=["style"], seed_column="training_seed")
    path = plot_metric_bars(table, tmp_path / "figs" / "table_3_4.png")
    assert _is_png(path)
    only_speed = plot_metric_bars(table, tmp_path / "speed.png", metrics=["avg_speed_mps"], thesis=None)
    assert _is_png(only_speed)


def test_metric_bars_bad_inputs(tmp_path):
    table = aggregate(_episodes(), by=["style"])
    with pytest.raises(ToolkitError, match="should end in .png"):
        plot_metric_bars(table, tmp_path / "bars.pdf")
    with pytest.raises(ToolkitError, match=r"metrics \['km_travelled'\] are not in"):
        plot_metric_bars(table, tmp_path / "bars.png", metrics=["km_travelled"])
    with pytest.raises(ToolkitError, match="nothing to plot at level 'seeds'"):
        plot_metric_bars(table, tmp_path / "bars.png", level="seeds")


def test_training_curves_from_csv(tmp_path):
    rows = [
        (style, t, min(60, t / 100 + offset), 0.05 * t / 1000, -1.0 / (1 + t / 1000))
        for style, offset in (("standard", 0), ("aggressive", 10))
        for t in range(0, 6000, 200)
    ]
    columns = ["style", "timesteps", "episode_length", "reward_high_speed", "reward_collision"]
    csv_path = tmp_path / "curves.csv"
    pd.DataFrame(rows, columns=columns).to_csv(csv_path, index=False)
    assert _is_png(plot_training_curves(csv_path, tmp_path / "fig_3_5.png", smooth=3))


def test_training_curves_bad_inputs(tmp_path):
    curves = pd.DataFrame({"style": ["a"], "timesteps": [1], "episode_length": [3.0]})
    with pytest.raises(ToolkitError, match="lack columns"):
        plot_training_curves(curves, tmp_path / "c.png", columns=["reward"])
    with pytest.raises(ToolkitError, match="no column 'steps'"):
        plot_training_curves(curves, tmp_path / "c.png", x="steps")
    with pytest.raises(ToolkitError, match="no such training-curve CSV"):
        plot_training_curves(tmp_path / "missing.csv", tmp_path / "c.png")


def test_load_sb3_monitor_file(tmp_path):
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(gym.make("CartPole-v1"), str(tmp_path / "standard"))
    lengths = []
    for seed in range(3):
        env.reset(seed=seed)
        done, n = False, 0
        while not done:
            _, _, terminated, truncated, _ = env.step(0)
            done, n = terminated or truncated, n + 1
        lengths.append(n)
    env.close()
    curves = load_monitor_csv(tmp_path / "standard.monitor.csv", style="standard")
    assert list(curves.columns[:4]) == ["style", "timesteps", "episode_length", "reward"]
    assert curves["episode_length"].tolist() == lengths
    assert curves["timesteps"].tolist() == np.cumsum(lengths).tolist()
    assert curves["reward"].tolist() == [float(n) for n in lengths]  # CartPole: +1 per step
    assert _is_png(plot_training_curves(curves, tmp_path / "monitor.png", columns=["episode_length"]))

    (tmp_path / "plain.csv").write_text("r,l,t\n1,1,0.1\n")
    with pytest.raises(ToolkitError, match="not an SB3 monitor file"):
        load_monitor_csv(tmp_path / "plain.csv")


def test_load_tensorboard_scalars(tmp_path):
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(tmp_path / "tb"))
    for step in (100, 200, 300):
        writer.add_scalar("rollout/ep_len_mean", step / 10, step)
        writer.add_scalar("rollout/ep_rew_mean", -1 + step / 300, step)
    writer.add_scalar("train/loss", 0.5, 200)
    writer.close()
    curves = load_tensorboard_scalars(tmp_path / "tb", style="comfort")
    assert list(curves.columns) == ["style", "timesteps", "ep_len_mean", "ep_rew_mean"]
    assert curves["timesteps"].tolist() == [100, 200, 300]
    assert curves["ep_len_mean"].tolist() == pytest.approx([10, 20, 30])
    renamed = load_tensorboard_scalars(tmp_path / "tb", {"train/loss": "loss"})
    assert renamed[["timesteps", "loss"]].values.tolist() == [[200, 0.5]]
    with pytest.raises(ToolkitError, match="has no scalars"):
        load_tensorboard_scalars(tmp_path / "tb", ["rollout/success_rate"])
