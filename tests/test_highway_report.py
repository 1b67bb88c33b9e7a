"""Report helpers: steps to collision-free training, the binned Fig. 3.5 curves and the style-ordering test."""

import json

import pandas as pd
import pytest

from toolkit.experiments.highway import steps_to_collision_free
from toolkit.experiments.highway_report import (
    CURVE_BIN,
    aggregated_runs,
    style_ordering,
    table_3_1_claims,
    table_3_5_claims,
    training_curves,
)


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
    assert "| 13.00 (3) | 9.00 (3) | +4.00 [+2.31, ∞) |" in table  # 4 - t(0.95, 2) × sqrt(1/3): its one-sided CI
    assert verdict(table, "aggressive most collisions", "aggressive > standard") == "holds"  # 50% vs 0%
    assert verdict(table, "aggressive fastest", "aggressive > standard") == "tie"
    assert "comfort" not in table.split("|---|")[-1]  # no comfort run: its claims are left out


def test_style_ordering_reports_a_reversal_and_a_single_seed(tmp_path):
    write_eval(tmp_path / "standard-maneuver", [([10], [0]), ([11], [0]), ([10], [0])])
    write_eval(tmp_path / "aggressive-maneuver", [([5], [0]), ([6], [0]), ([5], [0])])
    assert verdict(style_ordering(tmp_path), "aggressive most decision changes", "aggressive > standard") == "reversed"
    write_eval(tmp_path / "comfort-maneuver", [([3], [0])])
    assert verdict(style_ordering(tmp_path), "comfort slowest", "standard > comfort") == \
        "inconclusive: fewer than 2 values a side"
    assert style_ordering(tmp_path / "nothing") is None


def write_run(run, per_seed, steps=None):
    """A run folder (``toolkit highway``'s run.json) whose seed k has episodes of the given lengths and collisions,
    and, with ``steps``, the training step of seed k's first collision-free window."""
    for seed, (lengths, collided) in enumerate(per_seed):
        chunk = run / f"seed{seed}" / "eval" / "chunk000"
        chunk.mkdir(parents=True)
        pd.DataFrame({"training_seed": seed, "seed": range(len(lengths)), "style": run.name.split("-")[0],
                      "episode_length_s": lengths, "collided": collided, "decision_changes": 3.0,
                      "left_lane_changes": [float(seed)] * len(lengths)}).to_csv(chunk / "episodes.csv", index=False)
        if steps is not None:
            (run / f"seed{seed}" / "train.json").write_text(json.dumps({"steps_to_collision_free": steps[seed]}))
    (run / "run.json").write_text(json.dumps({"env_overrides": {}, "timesteps_per_seed": 1000}))
    (run / "aggregated.csv").write_text("style\n")


def test_the_report_aggregates_each_run_again_inside_each_quantitys_range(tmp_path):
    # two seeds far apart: the old t interval over 2 seeds (t = 12.7) ran below 0 s and past the 60 s episode
    write_run(tmp_path / "aggressive-maneuver", [([5.0, 7.0], [True, True]), ([60.0, 60.0], [False, False])])
    table = aggregated_runs(tmp_path, ["aggressive-maneuver", "comfort-maneuver"])
    assert set(table["run"]) == {"aggressive-maneuver"}
    seeds = table[table["level"] == "seeds"].set_index("metric")
    assert (seeds.loc["episode_length_s", "ci_low"], seeds.loc["episode_length_s", "ci_high"]) == (0.0, 60.0)
    assert seeds.loc["episode_length_s", "method"] == "t, clipped to [0, 60]"
    assert seeds.loc["collided_pct", "ci_low"] >= 0 and seeds.loc["collided_pct", "ci_high"] <= 100
    assert seeds.loc["left_lane_changes", "ci_low"] == 0.0
    assert aggregated_runs(tmp_path, ["comfort-maneuver"]) is None


def test_table_3_1_and_3_5_claims_are_tested_over_seeds_or_one_seeds_episodes(tmp_path):
    clean = [([60.0] * 4, [False] * 4)] * 2
    write_run(tmp_path / "standard-maneuver", clean, steps=[1000, 2000])
    write_run(tmp_path / "standard-low-level", [([30.0] * 20, [True, False] * 10)], steps=[50_000])
    table = table_3_1_claims(tmp_path)
    rows = {cells[1]: cells for cells in (line.split(" | ") for line in table.splitlines() if " > " in line)}
    assert rows["low-level > high-level"][2:4] == ["collided_pct", "50.00 (20)"]  # one seed: its 20 episodes
    assert rows["low-level > high-level"][7] == "holds"
    assert rows["low-level > high-level"][4] == "0.00 (2)"  # two seeds: their rates
    steps = rows["low-level > high-level, steps to collision-free training"]
    assert steps[7] == "inconclusive: fewer than 2 values a side"  # one low-level seed, no episodes behind it
    assert table_3_5_claims(tmp_path) is None  # no curriculum run
    write_run(tmp_path / "aggressive-maneuver", [([60.0] * 4, [True, False, False, False])] * 3)
    write_run(tmp_path / "aggressive-maneuver-curriculum", [([60.0] * 4, [False] * 4)] * 3)
    found = table_3_5_claims(tmp_path)
    assert "| aggressive > aggressive curriculum | collided_pct | 25.00 (3) | 0.00 (3) |" in found
    assert found.count("| holds |") == 1 and "comfort" not in found.split("|---|")[-1]
