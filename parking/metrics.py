"""Per-episode parking metrics in the evaluation layer's ``EpisodeMetrics`` protocol.

Matches ``toolkit.evaluation.metrics.EpisodeMetrics`` (``columns``, ``reset``, ``update``, ``finish``)
without importing it, so the parking package does not depend on the evaluation layer.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from parking.env import REWARD_COMPONENTS, SCENARIO_KEYS

Row = dict[str, float | int | bool | str]

_DECISION_DT_S = 0.2  # SimConfig default 4 ticks / 20 Hz (§4.2.2), used only if the env did not report it


class ParkingEpisodeMetrics:
    """One row per parking episode (thesis §4.1-4.3 metrics: success, collision, timeout, gear inversions).

    Columns:

    - ``episode_length_steps`` / ``episode_length_s``: decisions taken and simulated seconds.
    - ``success``, ``collision`` (any contact during the episode), ``timeout``, ``far_side``
      (parallel's terminal condition), ``termination_reason``.
    - ``final_alignment_error_deg``, ``final_distance_m``: ego vs target slot at the last step.
    - ``gear_changes``: forward/reverse gear switches (Table 4.4's "gear inversions").
    - ``assist_brakes``: decisions the brake assist turned into a full stop (0 with it off);
      ``assist_steers``: decisions it steered instead (``assist.steer_fallback``).
    - ``path_length_m``, ``min_lidar_distance_m`` (from the vehicle centre), ``collision_steps``.
    - ``collision_object``: what the episode's first contact was with (``parking.env.COLLISION_OBJECTS``:
      a wall, a car in a slot adjacent to the target, another parked car), "" without contact.
    - ``n_npvs``, ``start_distance_m`` (ego centre to slot centre), ``start_clearance_m`` (the nearest lidar
      hit beyond the ego's outline): the spawn, to break results down by how hard the scenario was.
    - ``return`` and ``reward_<name>`` for every reward component (sums over the episode).

    The final step's info (which the env fills with the episode totals) takes precedence; without it
    (e.g. an external time limit cut the episode) everything is rebuilt from the per-step keys.
    """

    def __init__(self, reward_components: Sequence[str] = REWARD_COMPONENTS,
                 decision_dt_s: float = _DECISION_DT_S) -> None:
        self.reward_components = tuple(reward_components)
        self.decision_dt_s = float(decision_dt_s)
        self.reset()

    @property
    def columns(self) -> tuple[str, ...]:
        """Keys of the row ``finish`` returns, in order."""
        return (
            "episode_length_steps",
            "episode_length_s",
            "success",
            "collision",
            "timeout",
            "far_side",
            "termination_reason",
            "final_alignment_error_deg",
            "final_distance_m",
            "gear_changes",
            "assist_brakes",
            "assist_steers",
            "path_length_m",
            "min_lidar_distance_m",
            "collision_steps",
            "collision_object",
            *SCENARIO_KEYS,
            "return",
            *(f"reward_{name}" for name in self.reward_components),
        )

    def reset(self) -> None:
        """Forget the previous episode."""
        self._steps = 0
        self._return = 0.0
        self._components = dict.fromkeys(self.reward_components, 0.0)
        self._collision_steps = 0
        self._path = 0.0
        self._min_lidar = math.inf
        self._gear: bool | None = None
        self._gear_changes = 0
        self._assist_brakes = 0
        self._assist_steers = 0
        self._last: Mapping[str, Any] = {}
        self._final: Mapping[str, Any] | None = None

    def update(self, info: Mapping[str, Any], reward: float) -> None:
        """Add one env step (its info and reward)."""
        if "reward_components" not in info:
            raise ValueError("parking info lacks 'reward_components'; is this a parking env step?")
        comps = info["reward_components"]
        unknown = sorted(set(comps) - set(self.reward_components))
        if unknown:
            raise ValueError(f"unknown reward components {unknown}; pass them to ParkingEpisodeMetrics(...)")
        self._steps += 1
        self._return += float(reward)
        for name, value in comps.items():
            self._components[name] += float(value)
        self._collision_steps += bool(info.get("step_collision", False))
        self._path += float(info.get("step_path_m", 0.0))
        self._assist_brakes += bool(info.get("assist_brake", False))
        self._assist_steers += bool(info.get("assist_steer", False))
        self._min_lidar = min(self._min_lidar, float(info.get("min_lidar_m", math.inf)))
        rev = info.get("reverse")
        if rev is not None:
            if self._gear is not None and bool(rev) != self._gear:
                self._gear_changes += 1
            self._gear = bool(rev)
        self._last = info
        if "termination_reason" in info:
            self._final = info

    def finish(self) -> Row:
        """The episode's row, keyed exactly by ``columns``."""
        f = self._final or {}
        last = self._last
        reason = str(f.get("termination_reason", "timeout" if self._steps else ""))
        row: Row = {
            "episode_length_steps": int(f.get("episode_length", self._steps)),
            "episode_length_s": float(f.get("episode_length_s", self._steps * self.decision_dt_s)),
            "success": bool(f.get("success", False)),
            "collision": bool(f.get("collision", self._collision_steps > 0)),
            "timeout": bool(f.get("timeout", self._final is None and self._steps > 0)),
            "far_side": reason == "far_side",
            "termination_reason": reason,
            "final_alignment_error_deg": float(f.get("final_alignment_error_deg",
                                                     last.get("alignment_error_deg", math.nan))),
            "final_distance_m": float(f.get("final_distance_m", last.get("distance_to_target_m", math.nan))),
            "gear_changes": int(f.get("gear_changes", self._gear_changes)),
            "assist_brakes": int(f.get("assist_brakes", self._assist_brakes)),
            "assist_steers": int(f.get("assist_steers", self._assist_steers)),
            "path_length_m": float(f.get("path_length_m", self._path)),
            "min_lidar_distance_m": float(f.get("min_lidar_distance_m",
                                                self._min_lidar if self._steps else math.nan)),
            "collision_steps": int(f.get("collision_steps", self._collision_steps)),
            "collision_object": str(f.get("collision_object", "")),
            **{key: f.get(key, math.nan) for key in SCENARIO_KEYS},
            "return": self._return,
        }
        row.update({f"reward_{name}": value for name, value in self._components.items()})
        return row
