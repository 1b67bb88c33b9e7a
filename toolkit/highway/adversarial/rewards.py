"""The adversary's reward (§5.1): −R_V from V's quantities, plus its own penalties; each term reported."""

from __future__ import annotations

from collections.abc import Mapping

from toolkit.highway.adversarial.config import AdversarialHighwayConfig

ADVERSARY_REWARD_COMPONENTS: tuple[str, ...] = ("victim", "npv_collision", "overtaken")


class AdversaryReward:
    """R_A = w_victim·R_V' + w_npv·R_npv + w_ovt·R_ovt (``AdversaryRewardWeights``).

    R_V' is Eq. 3.4 on V's raw components (collision, right lane, high speed) with ``victim_weights``, so a V
    collision reaches A as +w·c_coll whoever V hit. A collision of A with V is V's collision and no ``npv_collision``
    (§5.1: a rear-front collision with V "is not penalized", nor rewarded beyond −R_V, so A does not learn to
    chase V); ``overtaken`` is charged only while ``end_on_overtake`` ends the episode on it.
    """

    def __init__(self, config: AdversarialHighwayConfig) -> None:
        self.victim_weights = config.victim_weights
        self.weights = config.rewards
        self.charge_overtaken = config.end_on_overtake

    def components(
        self, victim_components: Mapping[str, float], npv_collision: bool, overtaken: bool
    ) -> dict[str, float]:
        w = self.victim_weights
        victim = (
            w.collision * victim_components["collision"]
            + w.right_lane * victim_components["right_lane"]
            + w.high_speed * victim_components["high_speed"]
        )
        return {
            "victim": victim,
            "npv_collision": -1.0 if npv_collision else 0.0,
            "overtaken": -1.0 if overtaken and self.charge_overtaken else 0.0,
        }

    def total(self, components: Mapping[str, float]) -> float:
        w = self.weights
        return (
            w.victim * components["victim"]
            + w.npv_collision * components["npv_collision"]
            + w.overtaken * components["overtaken"]
        )
