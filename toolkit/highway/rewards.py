"""The reward of §3.1.4 (Eqs. 3.4–3.8), with each component reported separately."""

from __future__ import annotations

from toolkit.highway.config import HighwayConfig


class HighwayReward:
    """R = c_coll·R_coll + c_rml·R_rml + c_hs·R_hs; dense terms mapped to [0, 0.1], collision −1 as is."""

    def __init__(self, config: HighwayConfig) -> None:
        assert config.reward_weights is not None
        self.weights = config.reward_weights
        self.lanes = config.lanes
        self.scale = config.dense_reward_scale
        self.v_min, self.v_max = config.high_speed_range

    def right_lane(self, lane: int) -> float:
        """Eq. 3.6 with SUMO's indexing (lane 0 = rightmost): highest on the right, 0 on the leftmost."""
        if self.lanes == 1:
            return self.scale
        return self.scale * (self.lanes - 1 - lane) / (self.lanes - 1)

    def high_speed(self, speed: float) -> float:
        """Eqs. 3.7–3.8: linear in the 30–36 m/s range, clipped to [0, 1], then scaled."""
        scaled = (speed - self.v_min) / (self.v_max - self.v_min)
        return self.scale * min(max(scaled, 0.0), 1.0)

    def total(self, components: dict[str, float]) -> float:
        w = self.weights
        return (
            w.collision * components["collision"]
            + w.right_lane * components["right_lane"]
            + w.high_speed * components["high_speed"]
        )
