"""Per-episode columns of an adversarial highway episode: V's Table 5.1 metrics and what A did to get them."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from toolkit.evaluation.metrics import CombinedMetrics, HighwayEpisodeMetrics, Row


class AdversaryEpisodeMetrics:
    """A's side of an episode evaluated from V's view (``FrozenOthersEnv(others_info=True)``).

    - ``adversary_npv_collision``: A hit an NPV; ``adversary_hit_victim``: V and A collided.
    - ``adversary_time_ahead_s``: decisions A spent ahead of V, times the decision period.
    - ``adversary_cut_ins``: changes into V's lane just ahead of it; ``adversary_min_cut_in_ttc_s``: the smallest
      time-to-collision at a cut-in (NaN without a cut-in in which V was closing in).
    - ``adversary_overtaken``: V passed A.
    """

    def __init__(self, agent: str = "adversary_0", decision_period: float = 1.0) -> None:
        self.agent = agent
        self.decision_period = decision_period
        self.reset()

    @property
    def columns(self) -> tuple[str, ...]:
        return ("adversary_npv_collision", "adversary_hit_victim", "adversary_time_ahead_s", "adversary_cut_ins",
                "adversary_min_cut_in_ttc_s", "adversary_overtaken")

    def reset(self) -> None:
        self._npv = self._hit = self._overtaken = False
        self._ahead = self._cut_ins = 0
        self._ttc = math.inf

    def update(self, info: Mapping[str, Any], reward: float) -> None:
        mine = info.get("others", {}).get(self.agent)
        if mine is None:
            raise ValueError(f"info has no others[{self.agent!r}]: evaluate through a view with others_info=True")
        self._npv |= bool(mine["npv_collision"])
        self._hit |= bool(mine["victim_collision"])
        self._overtaken |= bool(mine["overtaken"])
        self._ahead += bool(mine["ahead_of_victim"])
        self._cut_ins += int(mine["cut_ins"])
        self._ttc = min(self._ttc, float(mine["cut_in_ttc"]))

    def finish(self) -> Row:
        return {
            "adversary_npv_collision": self._npv,
            "adversary_hit_victim": self._hit,
            "adversary_time_ahead_s": self._ahead * self.decision_period,
            "adversary_cut_ins": self._cut_ins,
            "adversary_min_cut_in_ttc_s": self._ttc if math.isfinite(self._ttc) else math.nan,
            "adversary_overtaken": self._overtaken,
        }


def victim_against_adversary(agent: str = "adversary_0", decision_period: float = 1.0) -> CombinedMetrics:
    """V's Table 3.4 / 5.1 columns and A's columns in one row."""
    return CombinedMetrics(HighwayEpisodeMetrics(), AdversaryEpisodeMetrics(agent, decision_period))
