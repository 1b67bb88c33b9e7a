"""The evaluation layer on the real highway env: a scripted episode whose metrics are known by hand."""

import math

import gymnasium as gym
import numpy as np
import pytest

from toolkit.evaluation import HighwayEpisodeMetrics, read_episodes, record_episodes, scripted_policy
from toolkit.highway import ENV_ID, Maneuver


class ScriptedScenario(gym.Wrapper):
    """Empty road, ego in the leftmost lane at 30 m/s: the recorder resets with seeds only."""

    def reset(self, *, seed=None, options=None):
        return self.env.reset(seed=seed, options={"ego_lane": 2, "ego_speed": 30.0, "npvs": []})


def test_recorder_metrics_match_a_hand_computed_episode(tmp_path):
    actions = [Maneuver.RIGHTMOST] * 12 + [Maneuver.KEEP_LANE] * 48
    env = ScriptedScenario(gym.make(ENV_ID))
    try:
        rows = list(record_episodes(env, scripted_policy(actions), HighwayEpisodeMetrics(), 1,
                                    base_seed=7, run_dir=tmp_path, constants={"style": "standard"}))
    finally:
        env.close()
    (row,) = rows
    # With no leader both maneuvers cruise: a = 0.5·(36 − v) (below the 3 m/s² cap), so over
    # k = 1..300 steps of 0.2 s, v_k = 36 − 6·0.9^k exactly.
    v = 36.0 - 6.0 * 0.9 ** np.arange(1, 301)
    accel = (v - np.concatenate([[30.0], v[:-1]])) / 0.2
    assert row["episode_length_s"] == pytest.approx(60.0)
    assert not row["collided"]
    assert row["avg_speed_mps"] == pytest.approx(v.mean(), rel=1e-9)
    assert row["km_travelled"] == pytest.approx(0.2 * v.sum() / 1000, rel=1e-9)
    assert row["avg_accel_mps2"] == pytest.approx(accel.mean(), rel=1e-6)
    assert math.isnan(row["avg_decel_mps2"])  # never braked
    assert (row["left_lane_changes"], row["right_lane_changes"]) == (0, 2)  # lane 2 -> 1 -> 0
    assert row["decision_changes"] == 1  # rightmost -> keep lane, once
    assert row["seed"] == 7
    table = read_episodes(tmp_path)
    assert len(table) == 1 and table.loc[0, "right_lane_changes"] == 2
