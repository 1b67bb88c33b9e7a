"""When a parking episode ends, and why (§4.2.1, §4.3.1): ``TERMINATION_REASONS``.

- success: all four ego corners inside the target slot grown by ``rules.slot_margin_m``, and, where the layout
  asks it, the alignment error below ``rules.success_max_alignment_deg`` and the speed at most
  ``rules.success_max_speed_mps``; checked every physics tick, so the car cannot drive through the slot between
  two decisions;
- misaligned_arrival (skewed, §4.3.1): in the slot at or above that alignment error, terminal where
  ``rules.misaligned_arrival_terminates``;
- far_side (parallel, §4.3.1): past the target centre by ``rules.far_side_offset_m`` towards the side away
  from the spawn, checked once per decision;
- collision: a contact while the phase's collisions are terminal (the env's physics loop decides it);
- timeout: ``sim.max_episode_steps`` decisions without any of those (a truncation, not a termination).
"""

from __future__ import annotations

import math

from parking.config import LayoutRules, VehicleConfig
from parking.geometry import axis_error
from parking.layouts import Slot

TERMINATION_REASONS: tuple[str, ...] = ("success", "collision", "misaligned_arrival", "far_side", "timeout")


class Termination:
    """The episode's target slot and layout rules, and the tests on them; ``set_target`` at each reset."""

    def __init__(self, rules: LayoutRules, vehicle: VehicleConfig, max_episode_steps: int) -> None:
        self.rules = rules
        self._hl, self._hw = 0.5 * vehicle.length_m, 0.5 * vehicle.width_m
        self._max_steps = max_episode_steps
        self._tx = self._ty = self._tyaw = 0.0
        self._tc, self._ts = 1.0, 0.0
        self._half_len_lim = self._half_wid_lim = 0.0

    def set_target(self, slot: Slot, yaw: float) -> None:
        """The slot to park in, with the heading that counts as aligned (``target_reversed`` turns it by 180°)."""
        self._tx, self._ty, self._tyaw = slot.cx, slot.cy, yaw
        self._tc, self._ts = math.cos(slot.yaw), math.sin(slot.yaw)
        m = self.rules.slot_margin_m
        self._half_len_lim = 0.5 * slot.length + m
        self._half_wid_lim = 0.5 * slot.width + m

    def in_target(self, x: float, y: float, yaw: float) -> bool:
        """All four ego corners inside the target slot grown by the margin (pure math: runs every tick)."""
        c, s = self._tc, self._ts
        dx, dy = x - self._tx, y - self._ty
        lon = c * dx + s * dy
        lat = -s * dx + c * dy
        hl_lim, hw_lim = self._half_len_lim, self._half_wid_lim
        if abs(lon) > hl_lim or abs(lat) > hw_lim:
            return False
        rel = yaw - self._tyaw
        cr, sr = math.cos(rel), math.sin(rel)
        hl, hw = self._hl, self._hw
        # Extent of the rotated car box along the slot axes.
        ext_lon = abs(cr) * hl + abs(sr) * hw
        ext_lat = abs(sr) * hl + abs(cr) * hw
        return abs(lon) + ext_lon <= hl_lim and abs(lat) + ext_lat <= hw_lim

    def arrival(self, yaw: float, speed: float) -> str | None:
        """For an ego in the slot: "success", "misaligned_arrival" (terminal by the rules), or None (play on)."""
        rules = self.rules
        err = axis_error(yaw, self._tyaw, rules.heading_symmetric_slot)
        ok_angle = rules.success_max_alignment_deg is None or math.degrees(err) < rules.success_max_alignment_deg
        ok_speed = rules.success_max_speed_mps is None or abs(speed) <= rules.success_max_speed_mps
        if ok_angle and ok_speed:
            return "success"
        if not ok_angle and rules.misaligned_arrival_terminates:
            return "misaligned_arrival"
        return None

    def alignment_error_deg(self, yaw: float) -> float:
        """The angle [°] between the ego's axis and the target's (either way round for a symmetric slot)."""
        return math.degrees(axis_error(yaw, self._tyaw, self.rules.heading_symmetric_slot))

    def past_far_side(self, x: float, spawn_side: int) -> bool:
        """Parallel: past the far-side line, ``rules.far_side_offset_m`` beyond the target centre, away from spawn."""
        offset = self.rules.far_side_offset_m
        return spawn_side != 0 and offset is not None and -spawn_side * (x - self._tx) > offset

    def timed_out(self, steps: int) -> bool:
        """The decision budget is spent (truncation: reason "timeout")."""
        return steps >= self._max_steps
