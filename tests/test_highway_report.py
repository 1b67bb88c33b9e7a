"""Report helpers: steps to collision-free training, the binned Fig. 3.5 curves and the style-ordering test."""

import pandas as pd
import pytest

from toolkit.experiments.highway import steps_to_collision_free
from toolkit.experiments.highway_report import CURVE_BIN, style_ordering, training_curves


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


def write_eval(run, per_seed):
    """A run folder whose seed k has episodes with the given decision changes and collisions."""
    for seed, (changes, collided) in enumerate(per_seed):
        chunk = run / f"seed{seed}" / "eval" / "chunk000"
        chunk.mkdir(parents=True)
        pd.DataFrame({"training_seed": seed, "seed": range(len(changes)), "decision_changes": changes,
                      "collided": collided, "avg_speed_mps": 30.0, "left_lane_changes": 1.0,
                      "right_lane_changes": 1.0}).to_csv(chunk / "episodes.csv", index=False)
    (run / "aggregated.csv").write_text("style\n")


def verdict(table, claim, tested):
    (line,) = [row for row in table.splitlines() if row.startswith(f"| {claim} | {tested} |")]
    return line.split(" | ")[7]


def test_style_ordering_tests_each_claim_over_training_seeds(tmp_path):
    write_eval(tmp_path / "standard-maneuver", [([8, 10], [0, 0]), ([9, 9], [0, 0]), ([10, 8], [0, 0])])
    # aggressive: per-seed decision changes 12, 13, 14 and 1 collision in 2 episodes on each seed
    write_eval(tmp_path / "aggressive-maneuver", [([12, 12], [1, 0]), ([13, 13], [0, 1]), ([14, 14], [1, 0])])
    table = style_ordering(tmp_path)
    assert verdict(table, "aggressive most decision changes", "aggressive > standard") == "holds"
    assert "| 13.00 (3) | 9.00 (3) | +4.00 |" in table
    assert verdict(table, "aggressive most collisions", "aggressive > standard") == "holds"  # 50% vs 0%
    assert verdict(table, "aggressive fastest", "aggressive > standard") == "tie"
    assert "comfort" not in table.split("|---|")[-1]  # no comfort run: its claims are left out


def test_style_ordering_reports_a_reversal_and_a_single_seed(tmp_path):
    write_eval(tmp_path / "standard-maneuver", [([10], [0]), ([11], [0]), ([10], [0])])
    write_eval(tmp_path / "aggressive-maneuver", [([5], [0]), ([6], [0]), ([5], [0])])
    assert verdict(style_ordering(tmp_path), "aggressive most decision changes", "aggressive > standard") == "reversed"
    write_eval(tmp_path / "comfort-maneuver", [([3], [0])])
    assert verdict(style_ordering(tmp_path), "comfort slowest", "standard > comfort") == "needs 2 seeds a side"
    assert style_ordering(tmp_path / "nothing") is None
