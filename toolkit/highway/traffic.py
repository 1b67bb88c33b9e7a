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
    """Draw the ego and ``traffic.npv_count`` NPVs: on non-overlapping slots of a window around the ego, or
    with ``traffic.placement = "column"`` in a column ahead of it."""
    ego_lane = int(rng.integers(config.lanes))
    ego_s = float(rng.uniform(0.0, loop_length))
    ego = Placement(s=ego_s, lane=ego_lane, speed_factor=1.0)
    place = _column if config.traffic.placement == "column" else _window
    return ego, place(config, rng, ego, loop_length)


def _window(config: HighwayConfig, rng: np.random.Generator, ego: Placement, loop_length: float) -> list[Placement]:
    """Random slots ``min_spacing`` apart on every lane, jittered, so no two vehicles overlap at insertion
    (SUMO's insertion checks are off to insert everyone at t = 0, see the SUMO notes)."""
    traffic = config.traffic
    lo, hi = traffic.spawn_window
    offsets = np.arange(lo, hi, traffic.min_spacing)
    slots = [
        (lane, float(off))
        for lane in range(config.lanes)
        for off in offsets
        if lane != ego.lane or abs(off) >= traffic.ego_clearance
    ]
    count = min(_npv_count(config, rng), len(slots))
    chosen = rng.choice(len(slots), size=count, replace=False)
    jitter_max = (traffic.min_spacing - 8.0) / 2  # keeps ≥ 8 m (car + minGap) between neighbours
    npvs = []
    for k in sorted(chosen):
        lane, off = slots[k]
        s = (ego.s + off + float(rng.uniform(-jitter_max, jitter_max))) % loop_length
        npvs.append(Placement(s=s, lane=lane, speed_factor=_speed_factor(config, rng)))
    return npvs


def _column(config: HighwayConfig, rng: np.random.Generator, ego: Placement, loop_length: float) -> list[Placement]:
    """highway-env's placement: each NPV a jittered ``column_gap`` ahead of the previous one, on a random lane."""
    npvs, s = [], ego.s
    for _ in range(_npv_count(config, rng)):
        s += config.traffic.column_gap * float(rng.uniform(0.9, 1.1))
        lane = int(rng.integers(config.lanes))
        npvs.append(Placement(s=s % loop_length, lane=lane, speed_factor=_speed_factor(config, rng)))
    return npvs


def _npv_count(config: HighwayConfig, rng: np.random.Generator) -> int:
    lo, hi = config.traffic.npv_count
    return int(rng.integers(lo, hi + 1))


def _speed_factor(config: HighwayConfig, rng: np.random.Generator) -> float:
    """An NPV's desired speed over its lane's, clipped to ±20%."""
    return float(np.clip(rng.normal(1.0, config.traffic.speed_factor_std), 0.8, 1.2))
