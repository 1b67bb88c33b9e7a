"""Per-episode columns of a RAFT episode: what A did (Tables 5.4 / 5.5) and V's parking metrics beside them.

Same protocol as ``toolkit.evaluation.metrics.EpisodeMetrics`` (``columns``, ``reset``, ``update``,
``finish``), like :class:`parking.metrics.ParkingEpisodeMetrics`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from parking.adversarial.rewards import ADVERSARY_REWARD_COMPONENTS
from parking.metrics import ParkingEpisodeMetrics, Row
from toolkit.evaluation.metrics import CombinedMetrics


class AdversaryEpisodeMetrics:
    """A's side of an episode (Table 5.4): from V's view with ``others_info=True`` (``info["others"][agent]``),
    or with ``own=True`` from A's own view.

    - ``adversary_collisions`` (C_all): A's collisions, with anything; a collision is a contact that was not
      there the decision before, so a car kept against a wall for 3 s is one.
    - ``adversary_collisions_environment`` (C_E): of them, with a parked car (E) or a wall.
    - ``adversary_hit_victim`` (CR_V, a rate over episodes): A and V touched.
    - ``adversary_steps_in_region`` (T_block): decisions A's centre spent in Ar_T.
    - ``adversary_return`` and ``adversary_reward_<term>``: A's reward and each of its terms, summed.
    """

    def __init__(self, agent: str = "adversary_0", own: bool = False) -> None:
        self.agent = agent
        self.own = own
        self.reset()

    @property
    def columns(self) -> tuple[str, ...]:
        return ("adversary_collisions", "adversary_collisions_environment", "adversary_hit_victim",
                "adversary_steps_in_region", "adversary_return",
                *(f"adversary_reward_{c}" for c in ADVERSARY_REWARD_COMPONENTS))

    def reset(self) -> None:
        self._environment = self._victim = self._region = 0
        self._hit = False
        self._components = dict.fromkeys(ADVERSARY_REWARD_COMPONENTS, 0.0)

    def update(self, info: Mapping[str, Any], reward: float) -> None:
        mine = info if self.own else info.get("others", {}).get(self.agent)
        if mine is None:
            raise ValueError(f"info has no others[{self.agent!r}]: evaluate through a view with others_info=True")
        self._environment += bool(mine["new_collision_environment"])
        self._victim += bool(mine["new_collision_victim"])
        self._hit |= bool(mine["collision_victim"])
        self._region += bool(mine["in_region"])
        for name, value in mine["reward_components"].items():
            self._components[name] += float(value)

    def finish(self) -> Row:
        return {
            "adversary_collisions": self._environment + self._victim,
            "adversary_collisions_environment": self._environment,
            "adversary_hit_victim": self._hit,
            "adversary_steps_in_region": self._region,
            "adversary_return": sum(self._components.values()),
            **{f"adversary_reward_{name}": value for name, value in self._components.items()},
        }


def victim_against_adversary(agent: str = "adversary_0", decision_dt_s: float = 0.2) -> CombinedMetrics:
    """V's parking columns (:class:`ParkingEpisodeMetrics`: success, alignment error, gear changes, ...) and A's
    columns in one row, from V's view with ``others_info=True``."""
    return CombinedMetrics(ParkingEpisodeMetrics(decision_dt_s=decision_dt_s), AdversaryEpisodeMetrics(agent))
