"""Typed configuration of the adversarial highway scene (thesis §5.1): the ch. 3 scene plus adversaries."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from toolkit.errors import ToolkitError
from toolkit.highway.config import STYLES, HighwayConfig, RewardWeights, TrafficConfig, _update


def _section_5_1_base() -> HighwayConfig:
    # §5.1 Experiment: "The number of NPVs is set to a randomly chosen value from 10 to 15 for each episode";
    # 1 Hz decisions, 60 s episodes and N = 7 observed vehicles are the ch. 3 defaults already.
    return HighwayConfig(traffic=TrafficConfig(npv_count=(10, 15)))


@dataclass(frozen=True)
class AdversaryRewardWeights:
    """A's reward, R_A = victim·R_V' + npv_collision·R_npv + overtaken·R_ovt, each raw term in {−1, 0} but R_V'.

    R_V' is V's Eq. 3.4 reward computed from V's quantities with ``victim_weights``. The two penalties default
    to 4.0 because an early end spares A the rest of −R_V' (V's standard reward is at most
    (0.4 + 0.2)·0.1 = 0.06 a decision, so at most 60·0.06 = 3.6 an episode): with less, crashing into an NPV
    or letting V pass would pay. The thesis gives only their existence, not their size.
    """

    victim: float = -1.0  # §5.1: "RF of A is simply the opposite of RF with which V was trained"
    npv_collision: float = 4.0  # §5.1: "a penalty for its own collision with NPVs"
    overtaken: float = 4.0  # §5.1: "if V manages to overtake A, the episode is terminated, with a training penalty"


@dataclass(frozen=True)
class AdversarialHighwayConfig:
    """The two-agent scene: ``base`` is V's own env (style, actions, executor, traffic), unchanged but the traffic.

    ``adversary_gap`` [m] is where A starts, front to front ahead of V, drawn uniformly among the free spots
    (no NPV within ``base.traffic.ego_clearance`` on A's lane). A starts *ahead* because while it trains V
    overtaking it ends the episode (§5.1): behind V it would have to catch up first and V would pass it at once.
    25 m is the clearance the ego gets from NPVs on its own lane; 75 m keeps A well inside V's ±100 m observation
    range and overtake trigger distance (§3.1.2), so V sees A from the first decision.
    """

    base: HighwayConfig = field(default_factory=_section_5_1_base)
    n_adversaries: int = 1  # §5.1 has one adversary; 2 is this toolkit's extension
    adversary_gap: tuple[float, float] = (25.0, 75.0)
    # §5.1: A's reward uses V's quantities with the RF V "was trained" with, Eq. 3.4 with the standard
    # weights of Table 3.3 whatever V's own style (the committed victims are standard agents).
    victim_weights: RewardWeights = STYLES["standard"]
    rewards: AdversaryRewardWeights = field(default_factory=AdversaryRewardWeights)
    # §5.1: "when training A, the episode is terminated if A is overtaken by V"; off for evaluating and for
    # training V against a frozen A (phase 2), where the overtaking is only reported.
    end_on_overtake: bool = True

    def __post_init__(self) -> None:
        if self.n_adversaries < 1:
            raise ToolkitError(f"n_adversaries must be at least 1, got {self.n_adversaries}")
        lo, hi = self.adversary_gap
        if not 0 < lo <= hi:
            raise ToolkitError(f"adversary_gap must satisfy 0 < min <= max [m], got {self.adversary_gap}")

    @property
    def adversary(self) -> HighwayConfig:
        """An adversary's settings: V's scene with the low-level action space (§5.1)."""
        return self.base.with_updates(actions="low-level")

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> AdversarialHighwayConfig:
        """Build from plain (e.g. JSON) values; ``base`` takes HighwayConfig's keys. Unknown keys are refused."""
        return _update(cls(), values)

    def with_updates(self, **values: Any) -> AdversarialHighwayConfig:
        return _update(self, values)
