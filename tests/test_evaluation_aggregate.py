"""Confidence intervals and aggregation on samples whose answers are worked out by hand."""

import math

import pandas as pd
import pytest

from toolkit.errors import ToolkitError
from toolkit.evaluation import aggregate, t_interval, totals, wilson_interval
from toolkit.evaluation.stats import (
    TOO_FEW,
    claim_row,
    claim_verdict,
    clip_interval,
    seed_wilson_interval,
    t_cdf,
    t_quantile,
    welch_greater,
    welch_lower_bound,
)


@pytest.mark.parametrize(
    ("df", "expected"),  # two-sided 95% critical values from a printed t table
    [(1, 12.7062047), (2, 4.3026527), (4, 2.7764451), (5, 2.5705818), (9, 2.2621572), (30, 2.0422725)],
)
def test_t_quantile_matches_t_table(df, expected):
    assert t_quantile(0.975, df) == pytest.approx(expected, abs=1e-6)
    assert t_cdf(expected, df) == pytest.approx(0.975, abs=1e-7)
    assert t_quantile(0.025, df) == pytest.approx(-expected, abs=1e-6)


def test_t_interval_on_known_sample():
    # 1..5: mean 3, s = sqrt(2.5), se = 0.707107, t(0.975, 4) = 2.776445 -> half width 1.963243
    ci = t_interval([1, 2, 3, 4, 5, float("nan")])
    assert ci.n == 5 and ci.mean == 3.0
    assert ci.low == pytest.approx(1.036757, abs=1e-6) and ci.high == pytest.approx(4.963243, abs=1e-6)
    assert ci.half_width == pytest.approx(1.963243, abs=1e-6)
    one = t_interval([7.0])
    assert one.mean == 7.0 and math.isnan(one.low) and math.isnan(one.high)


def test_welch_greater_on_known_samples():
    # 1..4 vs 0..3: difference 1, s²/n = 5/12 each, t = 1/sqrt(5/6) = 1.095445, Welch df = 6 -> p = 0.157667
    assert welch_greater([1, 2, 3, 4], [0, 1, 2, 3]) == pytest.approx(0.157667, abs=1e-6)
    assert welch_greater([0, 1, 2, 3], [1, 2, 3, 4]) == pytest.approx(1 - 0.157667, abs=1e-6)
    assert welch_greater([10, 11, 10, 11], [0, 1, 0, 1]) < 1e-4
    assert welch_greater([0.0, 0.0, float("nan")], [0.0, 0.0]) == 1.0  # constant and equal: no ordering
    assert welch_greater([1.0, 1.0], [0.0, 0.0]) == 0.0
    with pytest.raises(ValueError, match="at least 2 values per group"):
        welch_greater([1.0], [0.0, 1.0])


def test_wilson_interval_on_known_sample():
    # 12 collisions in 1000: center (p + z²/2n)/(1 + z²/n) = 0.013867, half 0.006990
    ci = wilson_interval(12, 1000)
    assert ci.mean == 0.012
    assert ci.low == pytest.approx(0.0068776, abs=1e-6) and ci.high == pytest.approx(0.0208573, abs=1e-6)
    zero = wilson_interval(0, 100)  # no collisions still gives an upper bound (Wald would give [0, 0])
    assert zero.low == 0.0 and zero.high == pytest.approx(0.036994, abs=1e-5)


def _episodes():
    return pd.DataFrame(
        {
            "style": ["standard"] * 6 + ["comfort"] * 2 + ["standard"],
            "training_seed": [0, 0, 1, 1, 2, 2, 0, 0, 0],
            "episode": [0, 1, 0, 1, 0, 1, 0, 1, 2],
            "seed": [0, 1, 0, 1, 0, 1, 0, 1, 2],
            "avg_speed_mps": [30, 32, 28, 30, 31, 33, 24, 23, 1000],
            "avg_decel_mps2": [-4, float("nan"), -5, -3, -4, -6, -2, -3, 99],
            "collided": pd.array([False, True, False, False, False, False, False, False, None], "boolean"),
            "error": [""] * 8 + ["RuntimeError: SUMO crashed"],  # the failed last row must be ignored
        }
    )


def _cell(table, style, metric, level):
    rows = table[(table["style"] == style) & (table["metric"] == metric) & (table["level"] == level)]
    assert len(rows) == 1
    return rows.iloc[0]


def test_aggregate_pooled_and_over_seeds():
    table = aggregate(_episodes(), by=["style"], seed_column="training_seed")
    assert list(table.columns) == ["style", "metric", "level", "mean", "ci_low", "ci_high", "n", "method"]
    assert list(dict.fromkeys(table["style"])) == ["standard", "comfort"]
    assert set(table["metric"]) == {"avg_speed_mps", "avg_decel_mps2", "collided_pct"}

    # pooled speed of standard: 30,32,28,30,31,33: mean 30.6667, s = 1.75119, t(0.975,5) = 2.570582
    pooled = _cell(table, "standard", "avg_speed_mps", "episodes")
    assert pooled["n"] == 6 and pooled["mean"] == pytest.approx(30.666667, abs=1e-6)
    assert pooled["ci_high"] - pooled["mean"] == pytest.approx(1.837767, abs=1e-5)
    # per-seed means 31, 29, 32: mean 30.6667, s = 1.527525, t(0.975,2) = 4.302653 -> half 3.794583
    seeds = _cell(table, "standard", "avg_speed_mps", "seeds")
    assert seeds["n"] == 3 and seeds["mean"] == pytest.approx(30.666667, abs=1e-6)
    assert seeds["ci_high"] - seeds["mean"] == pytest.approx(3.794583, abs=1e-5)

    # NaN decel left out: pooled n = 5, mean (-4-5-3-4-6)/5 = -4.4; per-seed -4, -4, -5 -> -4.3333
    assert _cell(table, "standard", "avg_decel_mps2", "episodes")[["mean", "n"]].tolist() == [-4.4, 5]
    assert _cell(table, "standard", "avg_decel_mps2", "seeds")["mean"] == pytest.approx(-13 / 3)

    # collision rate: 1 of 6 pooled (Wilson), per-seed 50%, 0%, 0% -> 16.67% with a t interval
    rate = _cell(table, "standard", "collided_pct", "episodes")
    assert rate["mean"] == pytest.approx(100 / 6) and rate["method"] == "wilson"
    assert rate["ci_low"] == pytest.approx(100 * wilson_interval(1, 6).low)
    seed_rate = _cell(table, "standard", "collided_pct", "seeds")  # Wilson at the seeds' effective episodes
    assert seed_rate["mean"] == pytest.approx(100 / 6) and seed_rate["method"] == "wilson, seed-clustered"
    expected = seed_wilson_interval([0.5, 0.0, 0.0], [2, 2, 2])
    assert seed_rate["ci_low"] == pytest.approx(100 * expected.low)
    assert seed_rate["ci_high"] == pytest.approx(100 * expected.high)


def test_one_training_seed_has_no_seed_interval():
    one_seed = _episodes().assign(training_seed=0)
    table = aggregate(one_seed, seed_column="training_seed", metrics=["collided"])
    rate = _cell(table, "standard", "collided_pct", "seeds")
    assert rate["n"] == 1 and rate["mean"] == pytest.approx(100 / 6)
    assert math.isnan(rate["ci_low"]) and math.isnan(rate["ci_high"])


def test_aggregate_without_seeds_and_without_groups():
    table = aggregate(_episodes(), by=["style"], metrics=["avg_speed_mps"])
    assert set(table["level"]) == {"episodes"} and len(table) == 2
    assert _cell(table, "comfort", "avg_speed_mps", "episodes")["mean"] == 23.5
    overall = aggregate(_episodes(), by=[], metrics=["avg_speed_mps"])
    assert overall["mean"].item() == pytest.approx((30 + 32 + 28 + 30 + 31 + 33 + 24 + 23) / 8)


def test_totals_for_table_3_1():
    episodes = _episodes().assign(km_travelled=[1.5] * 9)
    table = totals(episodes, by=["style"])
    standard = table[table["style"] == "standard"].set_index("metric")
    assert standard.loc["collided_total", "mean"] == 1 and standard.loc["km_travelled_total", "mean"] == 9.0
    assert standard.loc["km_travelled_total", "n"] == 6


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"by": ["driving_style"]}, "no column"),
        ({"metrics": ["speed"]}, "unknown metric column 'speed'"),
        ({"metrics": ["error"]}, "not numeric or bool"),
        ({"confidence": 95}, "confidence must be between 0 and 1"),
        ({"seed_column": "model_seed"}, "no column"),
    ],
)
def test_bad_aggregation_inputs(kwargs, message):
    with pytest.raises(ToolkitError, match=message):
        aggregate(_episodes(), **kwargs)


def test_no_complete_episodes_is_an_error():
    failed = _episodes().assign(error="boom")
    with pytest.raises(ToolkitError, match="no complete episodes"):
        aggregate(failed)


def test_seed_wilson_interval_on_known_samples():
    # rates 20% and 10% over 100 episodes each: p = 0.15, var of the mean 0.0025, n* = p(1-p)/0.0025 = 51, shrunk
    # by (z / t(0.975, 1))² = 0.0237945 to 1.213486 effective episodes; Wilson at p = 0.15 over them
    ci = seed_wilson_interval([0.2, 0.1], [100, 100])
    assert ci.mean == pytest.approx(0.15) and ci.n == 2
    assert ci.low == pytest.approx(0.0065438, abs=1e-6) and ci.high == pytest.approx(0.8254148, abs=1e-6)
    agree = seed_wilson_interval([0.0, 0.0, 0.0], [1000, 1000, 1000])  # no spread: the pooled Wilson interval
    pooled = wilson_interval(0, 3000)
    assert (agree.low, agree.high) == (pooled.low, pytest.approx(pooled.high)) and agree.high > 0
    one = seed_wilson_interval([0.3], [1000])
    assert one.mean == 0.3 and math.isnan(one.low) and math.isnan(one.high)


def test_clip_interval_keeps_a_missing_bound_missing():
    cut = clip_interval(t_interval([10.0, 58.0]), 0.0, 60.0)
    assert (cut.low, cut.high, cut.mean) == (0.0, 60.0, 34.0)
    assert math.isnan(clip_interval(t_interval([10.0]), 0.0, 60.0).low)


def _two_seeds():
    """Two training seeds far apart: a short, colliding seed and a long, clean one (the old t interval over 2 seeds
    with t(0.975, 1) = 12.7 leaves every bound)."""
    return pd.DataFrame({
        "training_seed": [0] * 4 + [1] * 4,
        "seed": list(range(8)),
        "episode_length_s": [8.0, 12.0, 10.0, 10.0, 60.0, 56.0, 60.0, 56.0],
        "collided": [True, True, True, False, False, False, False, False],
        "left_lane_changes": [0.0, 0.0, 0.0, 0.0, 2.0, 1.0, 1.0, 0.0],
        "avg_decel_mps2": [-0.1, -0.1, -0.1, -0.1, -3.0, -2.0, -2.0, -3.0],
    })


def test_intervals_over_two_seeds_stay_inside_what_the_quantity_can_take():
    episodes = _two_seeds()
    per_seed = episodes.groupby("training_seed")["episode_length_s"].mean()
    assert t_interval(per_seed).low < 0 and t_interval(per_seed).high > 60  # the defect: 34 ± 305 s for a 60 s episode
    table = aggregate(episodes, by=[], seed_column="training_seed", bounds={"episode_length_s": (0.0, 60.0)})
    rows = table.set_index(["metric", "level"])
    length = rows.loc[("episode_length_s", "seeds")]
    assert (length["ci_low"], length["ci_high"]) == (0.0, 60.0) and length["mean"] == pytest.approx(34.0)
    assert length["method"] == "t, clipped to [0, 60]"  # the table says which interval the row uses
    rate = rows.loc[("collided_pct", "seeds")]
    assert 0.0 <= rate["ci_low"] < rate["mean"] < rate["ci_high"] <= 100.0
    assert rate["method"] == "wilson, seed-clustered"
    # without bounds from the caller: a count is never negative, a deceleration never positive
    changes, decel = rows.loc[("left_lane_changes", "seeds")], rows.loc[("avg_decel_mps2", "seeds")]
    assert changes["ci_low"] == 0.0 and changes["method"] == "t, clipped to ≥ 0"
    assert decel["ci_high"] == 0.0 and decel["method"] == "t, clipped to ≤ 0"
    inside = rows.loc[("episode_length_s", "episodes")]  # 8 episodes: t(0.975, 7), still cut at 0 and 60
    assert inside["ci_low"] >= 0.0 and inside["ci_high"] <= 60.0


def test_three_seeds_need_no_change():
    episodes = pd.concat([_two_seeds(), _two_seeds().query("training_seed == 1").assign(training_seed=2)])
    table = aggregate(episodes, by=[], seed_column="training_seed", bounds={"episode_length_s": (0.0, 60.0)})
    length = table.set_index(["metric", "level"]).loc[("episode_length_s", "seeds")]
    assert length["n"] == 3 and 0.0 <= length["ci_low"] <= length["ci_high"] <= 60.0


def test_a_claim_against_a_given_value_is_a_one_sample_t_test_with_the_differences_ci():
    # 1..4 against 1: mean 2.5, se = sqrt(5/3 / 4) = 0.645497, t = 2.323790 with 3 df -> p = 0.051364
    assert welch_greater([1, 2, 3, 4], 1.0) == pytest.approx(0.051364, abs=1e-6)
    # 1..4 vs 0..3: difference 1 - t(0.95, 6) 1.943180 x se 0.912871; below 0 as p = 0.158 is above 0.05
    assert welch_lower_bound([1, 2, 3, 4], [0, 1, 2, 3]) == pytest.approx(-0.773873, abs=1e-6)
    row = claim_row("c", "a > b", "m", [1, 2, 3, 4], 1.0, "2 vs 1")  # 1.5 - t(0.95, 3) 2.353363 x 0.645497
    assert "| 2.50 (4) | 1.00 (given) | +1.50 [-0.02, ∞) | 0.051 | same direction, not significant |" in row
    assert claim_verdict([1.0], [0.0, 1.0]) == ("—", TOO_FEW)  # one seed a side: no test, inconclusive
