"""Per-episode traffic: how many NPVs, where, and how fast, drawn from the episode's seed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toolkit.highway.config import HighwayConfig


@dataclass(frozen=True)
class Placement:
    """Where a vehicle enters the loop at t = 0: loop coordinate s [m], lane, desired-speed factor."""

    s: float
    lane: int
    speed_factor: float


def draw_traffic(
    config: HighwayConfig, rng: np.random.Generator, loop_length: float
) -> tuple[Placement, list[Placement]]:
    """Draw the ego and ``traffic.npv_count`` NPVs on non-overlapping slots of a window around the ego
    (or, with ``traffic.placement = "column"``, in a column ahead of it).

    Slots are ``min_spacing`` apart on every lane and jittered, so no two vehicles overlap at insertion
    (SUMO's insertion checks are off to insert everyone at t = 0, see the SUMO notes).
    """
    traffic = config.traffic
    ego_lane = int(rng.integers(config.lanes))
    ego_s = float(rng.uniform(0.0, loop_length))
    ego = Placement(s=ego_s, lane=ego_lane, speed_factor=1.0)

    if traffic.placement == "column":
        return ego, _column(config, rng, ego, loop_length)
    lo, hi = traffic.spawn_window
    offsets = np.arange(lo, hi, traffic.min_spacing)
    slots = [
        (lane, float(off))
        for lane in range(config.lanes)
        for off in offsets
        if lane != ego_lane or abs(off) >= traffic.ego_clearance
    ]
    count = int(rng.integers(traffic.npv_count[0], traffic.npv_count[1] + 1))
    count = min(count, len(slots))
    chosen = rng.choice(len(slots), size=count, replace=False)
    jitter_max = (traffic.min_spacing - 8.0) / 2  # keeps ≥ 8 m (car + minGap) between neighbours
    npvs = []
    for k in sorted(chosen):
        lane, off = slots[k]
        jitter = float(rng.uniform(-jitter_max, jitter_max))
        factor = float(np.clip(rng.normal(1.0, traffic.speed_factor_std), 0.8, 1.2))
        npvs.append(Placement(s=(ego_s + off + jitter) % loop_length, lane=lane, speed_factor=factor))
    return ego, npvs


def _column(config: HighwayConfig, rng: np.random.Generator, ego: Placement, loop_length: float) -> list[Placement]:
    """highway-env's placement: each NPV a jittered ``column_gap`` ahead of the previous one, on a random lane."""
    traffic = config.traffic
    count = int(rng.integers(traffic.npv_count[0], traffic.npv_count[1] + 1))
    npvs, s = [], ego.s
    for _ in range(count):
        s += traffic.column_gap * float(rng.uniform(0.9, 1.1))
        lane = int(rng.integers(config.lanes))
        factor = float(np.clip(rng.normal(1.0, traffic.speed_factor_std), 0.8, 1.2))
        npvs.append(Placement(s=s % loop_length, lane=lane, speed_factor=factor))
    return npvs
