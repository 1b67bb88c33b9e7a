"""Report helpers: steps to collision-free training and the binned Fig. 3.5 curves."""

import pandas as pd
import pytest

from toolkit.experiments.highway import steps_to_collision_free
from toolkit.experiments.highway_report import CURVE_BIN, training_curves


def write_log(path, collided):
    rows = [{"timesteps": 1000 * (i + 1), "episode_length": 30.0 if c else 60.0, "collided": c,
             "reward_collision": -float(c), "reward_right_lane": 1.0, "reward_high_speed": 2.0}
            for i, c in enumerate(collided)]
    path.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(path, index=False)


def test_steps_to_collision_free_is_the_end_of_the_first_clean_window(tmp_path):
    log = tmp_path / "training_episodes.csv"
    write_log(log, [1, 0, 1] + [0] * 25)
    # episodes 4..23 (1-based) are the first 20 in a row without a collision: reached at step 23,000
    assert steps_to_collision_free(log, window=20) == 23_000
    write_log(log, [1, 0] * 30)
    assert steps_to_collision_free(log, window=20) is None
    assert steps_to_collision_free(tmp_path / "missing.csv") is None


def test_training_curves_average_each_style_per_bin(tmp_path):
    write_log(tmp_path / "standard-maneuver" / "seed0" / "training_episodes.csv", [1, 0, 0, 0])
    write_log(tmp_path / "standard-maneuver" / "seed1" / "training_episodes.csv", [0, 0, 0, 0])
    curves = training_curves(tmp_path, ["standard-maneuver", "comfort-maneuver"])
    assert list(curves["style"].unique()) == ["standard"]
    (row,) = curves.to_dict("records")  # 4,000 steps fit in the first bin
    assert row["timesteps"] == CURVE_BIN
    assert row["collided"] == pytest.approx(1 / 8)
    assert row["episode_length_norm"] == pytest.approx((30 + 60 * 7) / 8 / 60)
