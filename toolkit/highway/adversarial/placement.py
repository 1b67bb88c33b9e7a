"""Where the adversaries enter the loop: ahead of V, clear of the NPVs already drawn (§5.1 "inserted near V")."""

from __future__ import annotations

import numpy as np

from toolkit.highway.adversarial.config import AdversarialHighwayConfig
from toolkit.highway.traffic import Placement

GRID_STEP = 1.0  # [m] candidate start positions along adversary_gap


def place_adversaries(
    config: AdversarialHighwayConfig,
    rng: np.random.Generator,
    victim: Placement,
    npvs: list[Placement],
    loop_length: float,
) -> tuple[list[Placement], list[Placement]]:
    """Draw each adversary's start uniformly among the free (lane, gap) spots ahead of V; NPVs unchanged.

    A spot is free when no NPV or earlier adversary is within ``traffic.ego_clearance`` on its lane (the ego's
    own clearance, so A starts no closer to traffic than V does). NPVs are drawn first, as by the single-agent
    env for the same seed, so a seed gives V the same traffic with and without the adversary. Where no spot is
    free (dense traffic), the NPVs nearest the drawn spot on its lane are dropped: the returned list.
    """
    base = config.base
    clearance = base.traffic.ego_clearance
    lo, hi = config.adversary_gap
    gaps = np.arange(lo, hi + GRID_STEP / 2, GRID_STEP)
    npvs = list(npvs)
    placed: list[Placement] = []
    for _ in range(config.n_adversaries):
        occupied = [*npvs, *placed]
        occ_s = np.array([o.s for o in occupied])
        occ_lane = np.array([o.lane for o in occupied], dtype=np.int64)
        near = np.abs(_wrap(occ_s[None, :] - (victim.s + gaps)[:, None], loop_length)) < clearance  # gap × car
        free = [
            (lane, float(gap))
            for lane in range(base.lanes)
            for gap in gaps[~(near & (occ_lane == lane)[None, :]).any(axis=1)]
        ]
        if free:
            lane, gap = free[int(rng.integers(len(free)))]
        else:
            lane, gap = int(rng.integers(base.lanes)), float(rng.uniform(lo, hi))
            s = victim.s + gap
            npvs = [n for n in npvs if n.lane != lane or abs(_wrap(n.s - s, loop_length)) >= clearance]
        placed.append(Placement(s=(victim.s + gap) % loop_length, lane=lane, speed_factor=1.0))
    return placed, npvs


def _wrap(ds, length: float):
    return (ds + length / 2) % length - length / 2
