"""Traffic statistics the thesis describes (§3.1.1, Table 3.2), measured on the real simulation."""

import numpy as np
import pytest

from toolkit.highway import Maneuver
from toolkit.highway.config import HighwayConfig
from toolkit.highway.env import HighwayEnv
from toolkit.highway.traffic import draw_traffic


def vehicles_ahead(env: HighwayEnv, max_distance: float = 100.0) -> int:
    tr = env.traffic
    others = np.arange(len(tr.ids)) != tr.ego
    dx = env.sim.geometry.wrap(tr.s - tr.s[tr.ego])
    return int(((dx > 0) & (dx <= max_distance) & others).sum())


def test_traffic_density_and_lane_dependent_speeds_last_the_episode():
    env = HighwayEnv(config={"traffic": {"npv_count": [15, 20]}})  # §3.1.1's traffic (the default is Table 3.2's)
    ahead_at_start, end_speeds, end_counts = [], {0: [], 1: [], 2: []}, np.zeros(3)
    seeds = range(8)
    try:
        for seed in seeds:
            _, info = env.reset(seed=seed)
            assert 15 <= info["npv_count"] <= 20
            ahead_at_start.append(vehicles_ahead(env))
            for _ in range(60):
                _, _, terminated, truncated, _ = env.step(Maneuver.KEEP_LANE)
                if terminated or truncated:
                    break
            tr = env.traffic
            for i in np.flatnonzero(np.arange(len(tr.ids)) != tr.ego):
                end_speeds[int(tr.lane[i])].append(tr.vx[i])
                end_counts[tr.lane[i]] += 1
    finally:
        env.close()
    # §3.1.1: "about 7 to 8 vehicles ahead of the EV in a 0–100 m range"
    assert 6.0 <= np.mean(ahead_at_start) <= 9.0
    mean_speed = [np.mean(end_speeds[k]) for k in range(3)]
    assert mean_speed[0] < mean_speed[1] < mean_speed[2]  # slower on the right, faster on the left
    assert np.all(end_counts / len(seeds) >= 3.0)  # traffic has not all drifted into one lane


def _hardest_npv_braking(env: HighwayEnv, seeds: range) -> float:
    """Mean over episodes of the strongest NPV deceleration read at the first two decisions [m/s²]."""
    import libsumo

    worst = []
    for seed in seeds:
        env.reset(seed=seed)
        low = 0.0
        for _ in range(2):
            env.step(Maneuver.KEEP_LANE)
            low = min(low, *(libsumo.vehicle.getAcceleration(v) for v in libsumo.vehicle.getIDList() if v != "ego"))
        worst.append(low)
    return float(np.mean(worst))


@pytest.mark.parametrize("warmup, settled", [(0.0, False), (None, True)])
def test_warm_up_lets_the_insertion_braking_settle_before_the_first_decision(warmup, settled):
    env = HighwayEnv() if warmup is None else HighwayEnv(config={"traffic": {"warmup": warmup}})
    try:
        braking = _hardest_npv_braking(env, range(8))
    finally:
        env.close()
    assert (braking > -1.0) if settled else (braking < -2.0), braking


def left_lane_share_after(env: HighwayEnv, seconds: int, seeds: range) -> float:
    shares = []
    for seed in seeds:
        env.reset(seed=seed)
        for _ in range(seconds):
            env.step(Maneuver.KEEP_LANE)
        tr = env.traffic
        npv_lanes = tr.lane[np.arange(len(tr.ids)) != tr.ego]
        shares.append(np.mean(npv_lanes == 2))
    return float(np.mean(shares))


def test_npv_keep_right_decides_whether_equal_speed_traffic_drifts_out_of_the_left_lane():
    # Equal lane speeds and NPVs only ahead, as highway-env places them (pilot config in the README).
    traffic = {"lane_speeds": [22.5, 22.5, 22.5], "spawn_window": [30, 500]}
    seeds = range(6)
    shares = {}
    for keep_right in (5.0, 0.0):
        env = HighwayEnv(config={"traffic": {**traffic, "npv_keep_right": keep_right}})
        try:
            shares[keep_right] = left_lane_share_after(env, 30, seeds)
        finally:
            env.close()
    assert shares[5.0] < 0.15  # SUMO's keep-right pull empties the left lane
    assert shares[0.0] > 0.25  # without it the lanes keep their share of the traffic (1/3 at insertion)


def test_column_placement_puts_each_npv_a_jittered_gap_ahead_of_the_previous_one():
    config = HighwayConfig.from_dict({"traffic": {"placement": "column", "npv_count": [10, 10]}})
    loop = 4143.0
    lanes_seen = set()
    for seed in range(20):
        ego, npvs = draw_traffic(config, np.random.default_rng(seed), loop)
        assert len(npvs) == 10
        along = np.array([(n.s - ego.s) % loop for n in npvs])
        gaps = np.diff(np.concatenate([[0.0], along]))
        assert np.all((gaps >= 0.9 * 47.5 - 1e-9) & (gaps <= 1.1 * 47.5 + 1e-9))  # highway-env's U(0.9, 1.1)
        lanes_seen |= {n.lane for n in npvs}
    assert lanes_seen == {0, 1, 2}
