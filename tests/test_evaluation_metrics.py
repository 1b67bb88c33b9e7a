"""HighwayEpisodeMetrics against a synthetic episode whose Table 3.4 numbers are computed by hand."""

import math

import pytest

from toolkit.evaluation.metrics import EpisodeMetrics, HighwayEpisodeMetrics


def _info(time, speeds, accels, lane, left, right, maneuver, distance, collision, rc):
    return {
        "time": time,
        "speed": speeds[-1],
        "speeds": speeds,
        "accelerations": accels,
        "lane_index": lane,
        "lane_changes_left": left,
        "lane_changes_right": right,
        "maneuver": maneuver,
        "maneuver_name": f"m{maneuver}",
        "distance": distance,
        "collision": collision,
        "reward_components": rc,
    }


# 4 decisions: keep lane in lane 0, overtake to lane 1 (accelerate), keep overtaking (brake), go right
# and crash.
EPISODE = [
    (
        _info(1.0, (20, 20, 20, 20, 20), (0, 0, 0, 0, 0), 0, 0, 0, 1, 20.0, False,
              {"collision": 0, "right_lane": 0.1, "high_speed": 0.0}),
        0.02,
    ),
    (
        _info(2.0, (20.4, 21.0, 21.2, 21.2, 21.0), (2.0, 3.0, 1.0, 0.0, -1.0), 1, 1, 0, 2, 21.0, False,
              {"collision": 0, "right_lane": 0.0, "high_speed": 0.02}),
        0.008,
    ),
    (
        _info(3.0, (20.2, 19.4, 19.0, 19.0, 19.0), (-4.0, -4.0, -2.0, 0.0, 0.0), 1, 0, 0, 2, 19.3, False,
              {"collision": 0, "right_lane": 0.0, "high_speed": 0.0}),
        0.0,
    ),
    (
        _info(4.0, (19, 19, 19, 19, 19), (0, 0, 0, 0, 0), 0, 0, 1, 0, 19.0, True,
              {"collision": -1, "right_lane": 0.1, "high_speed": 0.0}),
        -2.98,
    ),
]  # fmt: skip

# By hand:
#   speeds: 100 + 104.8 + 96.6 + 95 = 396.4 over 20 substeps -> 19.82
#   negative accelerations: -1, -4, -4, -2 -> -11 / 4 = -2.75; positive: 2, 3, 1 -> 6 / 3 = 2.0
#   maneuvers 1, 2, 2, 0 -> 2 decision changes; distance 79.3 m; lanes 0, 1, 1, 0 -> share 0.5
EXPECTED = {
    "episode_length_s": 4.0,
    "collided": True,
    "km_travelled": 0.0793,
    "avg_speed_mps": 19.82,
    "avg_decel_mps2": -2.75,
    "avg_accel_mps2": 2.0,
    "decision_changes": 2,
    "left_lane_changes": 1,
    "right_lane_changes": 1,
    "rightmost_lane_share": 0.5,
    "return": -2.952,
    "reward_collision": -1.0,
    "reward_right_lane": 0.2,
    "reward_high_speed": 0.02,
}


def _run(metrics, episode):
    metrics.reset()
    for info, reward in episode:
        metrics.update(info, reward)
    return metrics.finish()


def test_hand_computed_episode():
    metrics = HighwayEpisodeMetrics()
    row = _run(metrics, EPISODE)
    assert list(row) == list(metrics.columns) == list(EXPECTED)
    for column, expected in EXPECTED.items():
        assert row[column] == pytest.approx(expected, abs=1e-12), column
    assert isinstance(row["collided"], bool)
    assert isinstance(row["decision_changes"], int)


def test_reset_forgets_previous_episode_and_no_braking_gives_nan():
    metrics = HighwayEpisodeMetrics()
    _run(metrics, EPISODE)
    calm = [EPISODE[0], EPISODE[0]]
    row = _run(metrics, calm)
    assert row["episode_length_s"] == 1.0
    assert row["collided"] is False
    assert row["decision_changes"] == 0  # the first decision is not a change
    assert row["left_lane_changes"] == row["right_lane_changes"] == 0
    assert math.isnan(row["avg_decel_mps2"]) and math.isnan(row["avg_accel_mps2"])
    assert row["avg_speed_mps"] == 20.0
    assert row["reward_collision"] == 0.0
    assert row["reward_right_lane"] == pytest.approx(0.2)


def test_first_decision_is_not_a_change_whatever_it_is():
    metrics = HighwayEpisodeMetrics()
    info = dict(EPISODE[0][0], maneuver=4)
    assert _run(metrics, [(info, 0.0)])["decision_changes"] == 0


def test_empty_episode_has_zero_length_and_nan_means():
    metrics = HighwayEpisodeMetrics()
    row = _run(metrics, [])
    assert row["episode_length_s"] == 0.0 and row["km_travelled"] == 0.0
    assert math.isnan(row["avg_speed_mps"])


def test_missing_info_key_and_unknown_component_are_clear_errors():
    metrics = HighwayEpisodeMetrics()
    info = dict(EPISODE[0][0])
    del info["accelerations"]
    with pytest.raises(ValueError, match="accelerations"):
        metrics.update(info, 0.0)
    info = dict(EPISODE[0][0], reward_components={"collision": 0, "lane_keeping": 1})
    with pytest.raises(ValueError, match="lane_keeping"):
        metrics.update(info, 0.0)


def test_custom_reward_components_define_columns():
    metrics = HighwayEpisodeMetrics(reward_components=("collision",))
    assert metrics.columns[-1] == "reward_collision"
    assert "reward_high_speed" not in metrics.columns
    assert isinstance(metrics, EpisodeMetrics)
