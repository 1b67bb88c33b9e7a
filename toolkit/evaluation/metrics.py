"""Per-episode metrics: turn the env's per-step ``info`` dicts into one table row.

A metrics object is fed every step of one episode and then asked for a row. Keeping it separate from
the recorder means the highway (ch. 3) and parking (ch. 4) experiments share the recording, resume and
aggregation code and differ only in this small class.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

Scalar = float | int | bool | str
Row = dict[str, Scalar]


@runtime_checkable
class EpisodeMetrics(Protocol):
    """Accumulates one episode's steps into a row of scalars.

    ``columns`` lists the keys ``finish`` returns, in order. The recorder needs them before the first
    episode ends (to write the CSV header, and to give a failed episode the same columns).
    """

    @property
    def columns(self) -> tuple[str, ...]: ...

    def reset(self) -> None:
        """Forget the previous episode; called right after ``env.reset``."""

    def update(self, info: Mapping[str, Any], reward: float) -> None:
        """Add one ``env.step``: that step's ``info`` and reward."""

    def finish(self) -> Row:
        """Return the episode's row, keyed exactly by ``columns``."""


NON_NEGATIVE = (0.0, math.inf)
# The values each episode column can take whatever the run (columns of the metrics classes here, in
# parking.metrics and in the adversaries' metrics): counts, lengths, durations, speeds and distances are >= 0, a
# braking deceleration <= 0, a share in [0, 1], an angle between two axes in [0, 180] degrees. The aggregation
# keeps every interval inside them; an episode's cap comes with the run (``episode_bounds``).
METRIC_BOUNDS: dict[str, tuple[float, float]] = {
    **dict.fromkeys(("episode_length_s", "km_travelled", "avg_speed_mps", "avg_accel_mps2", "decision_changes",
                     "left_lane_changes", "right_lane_changes"), NON_NEGATIVE),
    "avg_decel_mps2": (-math.inf, 0.0),
    "rightmost_lane_share": (0.0, 1.0),
    **dict.fromkeys(("adversary_time_ahead_s", "adversary_cut_ins", "adversary_min_cut_in_ttc_s"), NON_NEGATIVE),
    **dict.fromkeys(("episode_length_steps", "gear_changes", "assist_brakes", "assist_steers", "path_length_m",
                     "min_lidar_distance_m", "final_distance_m", "collision_steps"), NON_NEGATIVE),
    "final_alignment_error_deg": (0.0, 180.0),
    **dict.fromkeys(("adversary_collisions", "adversary_collisions_environment", "adversary_steps_in_region"),
                    NON_NEGATIVE),
    **dict.fromkeys(("plans", "planning_time_s", "first_plan_time_s", "planned_length_m", "planned_gear_changes",
                     "expansions"), NON_NEGATIVE),
}


def episode_bounds(duration_s: float) -> dict[str, tuple[float, float]]:
    """The bounds an episode of at most ``duration_s`` seconds adds to ``METRIC_BOUNDS`` (a highway episode: 60 s)."""
    return {"episode_length_s": (0.0, duration_s), "adversary_time_ahead_s": (0.0, duration_s)}


HIGHWAY_REWARD_COMPONENTS: tuple[str, ...] = ("collision", "right_lane", "high_speed")
"""Reward components of the highway env (thesis eq. 3.6-3.8): raw per-step values, before weighting."""

HIGHWAY_INFO_KEYS: tuple[str, ...] = (
    "time",
    "speeds",
    "accelerations",
    "lane_index",
    "lane_changes_left",
    "lane_changes_right",
    "maneuver",
    "distance",
    "collision",
    "reward_components",
)


class HighwayEpisodeMetrics:
    """The Table 3.4 / 3.5 columns of one highway episode.

    Columns (one row per episode):

    - ``episode_length_s``: the last step's ``info["time"]`` (0.0 for an episode without steps).
    - ``collided``: whether any step reported ``collision``.
    - ``km_travelled``: sum of ``distance`` / 1000.
    - ``avg_speed_mps``: mean of all simulation-substep speeds (``speeds``) in the episode.
    - ``avg_decel_mps2``: mean of the negative substep ``accelerations`` (a negative number; NaN if the
      ego never braked), ``avg_accel_mps2``: mean of the positive ones (NaN if none). Zero accelerations
      count in neither.
    - ``decision_changes``: steps whose ``maneuver`` differs from the previous step's (the first
      decision is not a change).
    - ``left_lane_changes``, ``right_lane_changes``: sums of ``lane_changes_left/right``.
    - ``rightmost_lane_share``: fraction of steps that ended in lane 0 (not in the thesis tables; it
      backs the thesis's "comfort keeps right" claim).
    - ``return``: sum of the rewards the env returned.
    - ``reward_<name>``: sum of each raw ``reward_components[name]``.
    """

    def __init__(self, reward_components: Sequence[str] = HIGHWAY_REWARD_COMPONENTS) -> None:
        self.reward_components = tuple(reward_components)
        self.reset()

    @property
    def columns(self) -> tuple[str, ...]:
        return (
            "episode_length_s",
            "collided",
            "km_travelled",
            "avg_speed_mps",
            "avg_decel_mps2",
            "avg_accel_mps2",
            "decision_changes",
            "left_lane_changes",
            "right_lane_changes",
            "rightmost_lane_share",
            "return",
            *(f"reward_{name}" for name in self.reward_components),
        )

    def reset(self) -> None:
        self._steps = 0
        self._time = 0.0
        self._collided = False
        self._distance_m = 0.0
        self._speed_sum, self._speed_n = 0.0, 0
        self._decel_sum, self._decel_n = 0.0, 0
        self._accel_sum, self._accel_n = 0.0, 0
        self._previous_maneuver: Any = None
        self._decision_changes = 0
        self._left, self._right = 0, 0
        self._rightmost_steps = 0
        self._return = 0.0
        self._components = dict.fromkeys(self.reward_components, 0.0)

    def update(self, info: Mapping[str, Any], reward: float) -> None:
        missing = [key for key in HIGHWAY_INFO_KEYS if key not in info]
        if missing:
            raise ValueError(
                f"highway info is missing {missing}; HighwayEpisodeMetrics needs {HIGHWAY_INFO_KEYS}"
            )
        components = info["reward_components"]
        unknown = sorted(set(components) - set(self.reward_components))
        if unknown:
            raise ValueError(
                f"unknown reward components {unknown}; "
                "pass them to HighwayEpisodeMetrics(reward_components=...)"
            )

        self._steps += 1
        self._time = float(info["time"])
        self._collided = self._collided or bool(info["collision"])
        self._distance_m += float(info["distance"])
        for speed in info["speeds"]:
            self._speed_sum += float(speed)
            self._speed_n += 1
        for accel in info["accelerations"]:
            accel = float(accel)
            if accel < 0:
                self._decel_sum += accel
                self._decel_n += 1
            elif accel > 0:
                self._accel_sum += accel
                self._accel_n += 1
        maneuver = info["maneuver"]
        if self._steps > 1 and maneuver != self._previous_maneuver:
            self._decision_changes += 1
        self._previous_maneuver = maneuver
        self._left += int(info["lane_changes_left"])
        self._right += int(info["lane_changes_right"])
        self._rightmost_steps += int(info["lane_index"]) == 0
        self._return += float(reward)
        for name, value in components.items():
            self._components[name] += float(value)

    def finish(self) -> Row:
        row: Row = {
            "episode_length_s": self._time,
            "collided": self._collided,
            "km_travelled": self._distance_m / 1000.0,
            "avg_speed_mps": _mean(self._speed_sum, self._speed_n),
            "avg_decel_mps2": _mean(self._decel_sum, self._decel_n),
            "avg_accel_mps2": _mean(self._accel_sum, self._accel_n),
            "decision_changes": self._decision_changes,
            "left_lane_changes": self._left,
            "right_lane_changes": self._right,
            "rightmost_lane_share": _mean(float(self._rightmost_steps), self._steps),
            "return": self._return,
        }
        row.update({f"reward_{name}": value for name, value in self._components.items()})
        return row


def _mean(total: float, count: int) -> float:
    return total / count if count else math.nan


class CombinedMetrics:
    """Several :class:`EpisodeMetrics` in one row, e.g. a victim's columns and its adversary's from one episode
    (their columns must not clash)."""

    def __init__(self, *parts: EpisodeMetrics) -> None:
        names = [c for part in parts for c in part.columns]
        clashes = sorted({c for c in names if names.count(c) > 1})
        if clashes:
            raise ValueError(f"combined metrics share columns {clashes}")
        self.parts = parts

    @property
    def columns(self) -> tuple[str, ...]:
        return tuple(c for part in self.parts for c in part.columns)

    def reset(self) -> None:
        for part in self.parts:
            part.reset()

    def update(self, info: Mapping[str, Any], reward: float) -> None:
        for part in self.parts:
            part.update(info, reward)

    def finish(self) -> Row:
        return {k: v for part in self.parts for k, v in part.finish().items()}
