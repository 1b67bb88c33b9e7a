"""Where an env counts the car as arrived, in the form a planner needs it (issue 35: one planner, every layout).

Each env says it through ``planning_goal()`` (``ParkingEnv``: the target slot grown by ``rules.slot_margin_m``;
``SceneEnv``: the garage's open lot, or the obstacle field's target disc), so
:meth:`parking.planning.HybridAStarPlanner.scene` needs no knowledge of lot names or scene kinds.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class GoalWindow:
    """The poses of the car's centre (not its rear axle) that the env's success test accepts.

    A rectangle ``2 half_along_m`` x ``2 half_across_m`` around (``cx``, ``cy``), its long axis at ``yaw``, with the
    car on one of ``headings`` (a slot: the whole car inside the slot grown by the margin, as slack around the
    centre); or, with ``round``, the disc of radius ``half_along_m`` (a point target: ``headings`` None, any
    heading counts).
    """

    cx: float
    cy: float
    yaw: float  # the window's axis: a slot's nose-in heading
    half_along_m: float  # slack of the car's centre along ``yaw`` (either way) ...
    half_across_m: float  # ... and across it, with the car on one of ``headings``
    headings: tuple[float, ...] | None  # car headings [rad] that count; None: any
    backed: bool  # a wall or a car closes the window's far end along ``yaw`` (comb slots, walled lots)
    round: bool = False  # the disc of radius ``half_along_m`` instead of the rectangle


__all__ = ["GoalWindow"]
