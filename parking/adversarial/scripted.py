"""§5.2.3's dynamic test: A as "a heuristic vehicle leaving a nearby parking slot", driven by a script.

The thesis tests V before and after RAFT "in a new test environment with a heuristic vehicle leaving a nearby
parking slot" (89% -> 93% success) and says nothing more about that car. This script is our reading of it, in
the same scene (``TwoCarSim``: the same physics, V's lidar and brake assist see A as they see the learned A):

1. A stands parked in a free slot next to V's target or facing it across the aisle (``LeaveSlotConfig``),
   nose-in or reversed in, clear of V's start.
2. After a random delay it pulls straight out at a fixed low speed (in reverse if parked nose-in) until its
   whole length is past the slot's opening line, so the swing of the turn clears both neighbours.
3. It turns at full lock until it heads along the aisle (away from the nearer wall when that end has no room for
   the turn), stops to change gear if it backed out, and drives along the aisle holding its heading.
4. At the end of the row (where the passage to the other aisle begins) it brakes and stands: it has left.

Where it departs from a person's driving, by choice: it never steers around V; it only brakes while its outline,
driven ``yield_gap_m`` further along its present arc, would touch V's (``yield_gap_m: null``: it never yields).
The pedals are set each decision to reach the target speed in one decision (the kinematic
model of Eq. 4.1, V's vehicle), so no controller gain needs a source.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from parking.adversarial.config import LeaveSlotConfig
from parking.config import VehicleConfig
from parking.geometry import polygons_overlap, rect_corners
from parking.layouts import LayoutGeometry, Slot

# reset options of the scene in the scripted mode, each fixing one of the script's draws (tests, figures)
SCRIPT_OPTIONS = ("adversary_slot", "adversary_parked", "leave_delay_s", "leave_direction")
PARKED = ("forward", "reverse")  # nose-in (leaves in reverse) or reversed in (leaves forward)
WAIT, OUT, TURN, STOP, DRIVE, DONE = "wait", "out", "turn", "stop", "drive", "done"
_EPS = 1e-6
_SWEEP_STEPS = 4  # points along the yield check's arc: 25 cm apart for the 1 m gap, finer than A's outline


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


class LeaveSlotDriver:
    """Plans A's start in a slot (``plan``) and gives A's action each decision (``action``); one per scene.

    The perpendicular lot only (the scene refuses others): its aisles run along x, its slots across them.
    """

    def __init__(self, config: LeaveSlotConfig, geometry: LayoutGeometry, vehicle: VehicleConfig,
                 decision_dt: float, clearance_m: float) -> None:
        self.config = config
        self.geometry = geometry
        self.vehicle = vehicle
        self.dt = decision_dt
        self.clearance = clearance_m
        v = vehicle
        beta = math.atan(v.rear_axle_to_cg_m / v.wheelbase_m * math.tan(math.radians(v.max_steer_deg)))
        self.turn_radius_m = v.rear_axle_to_cg_m / math.sin(beta)  # the centre's radius at full lock
        self._turn_per_decision = config.speed_mps * self.dt / self.turn_radius_m  # heading change at full lock
        self.phase = WAIT
        self.slot: Slot | None = None

    # --- the start -----------------------------------------------------------------------------------
    def candidates(self, target_index: int, npv_slots: tuple[int, ...]) -> list[Slot]:
        """The free slots "nearby" (§5.2.3): along the target's row or facing it, within ``reach_slots``."""
        slots, target = self.geometry.slots, self.geometry.slots[target_index]
        aisle = self._aisle_of(target)
        reach = self.config.reach_slots * target.width + _EPS
        return [s for s in slots if s.index != target_index and s.index not in npv_slots
                and self._aisle_of(s) == aisle and abs(s.cx - target.cx) <= reach]

    def plan(self, rng: np.random.Generator, target_index: int, npv_slots: tuple[int, ...],
             victim_corners: np.ndarray, options: dict[str, Any]) -> tuple[float, float, float]:
        """Draw A's slot, parking alignment, direction and delay (options fix any); A's start pose."""
        slot_draw, parked_draw = float(rng.random()), int(rng.integers(2))
        direction_draw = 1.0 if rng.random() < 0.5 else -1.0
        lo, hi = self.config.delay_s
        delay = float(rng.uniform(lo, hi))
        parked = options.get("adversary_parked", PARKED[parked_draw] if self.config.random_alignment else "forward")
        if parked not in PARKED:
            raise ValueError(f"adversary_parked must be one of {PARKED}, got {parked!r}")
        free = self.candidates(target_index, npv_slots)
        clear = [s for s in free if not self._overlaps_victim(s, parked, victim_corners)]
        if "adversary_slot" in options:
            index = int(options["adversary_slot"])
            slot = self.geometry.slots[index]
            if index in npv_slots or index == target_index or self._overlaps_victim(slot, parked, victim_corners):
                raise ValueError(f"adversary_slot {index} is the target, a parked car's or overlaps V's start")
        elif clear:
            slot = clear[min(int(slot_draw * len(clear)), len(clear) - 1)]
        else:
            raise RuntimeError(f"no free slot near target {target_index} clear of the victim's start")
        self.slot = slot
        self.reverse_out = parked == "forward"
        self.yaw0 = slot.yaw if self.reverse_out else _wrap(slot.yaw + math.pi)
        direction = float(options.get("leave_direction", direction_draw))
        if direction not in (1.0, -1.0):
            raise ValueError(f"leave_direction must be 1 or -1, got {direction!r}")
        if "leave_direction" not in options and not self._room(slot, direction):
            direction = -direction
        self.direction = direction
        self.heading = 0.0 if direction > 0 else math.pi  # along the aisle
        self.delay_s = float(options.get("leave_delay_s", delay))
        xs = [s.cx for s in self.geometry.slots if abs(s.cy - slot.cy) < _EPS]
        self.row_end = (max(xs) if direction > 0 else min(xs)) + direction * 0.5 * slot.width
        self.phase = WAIT
        return slot.cx, slot.cy, self.yaw0

    def _aisle_of(self, slot: Slot) -> int | None:
        """The drivable rectangle a slot opens onto (just outside its opening line)."""
        ux, uy = math.cos(slot.yaw), math.sin(slot.yaw)
        reach = 0.5 * slot.length + 0.5  # half a metre past the opening line
        x, y = slot.cx - reach * ux, slot.cy - reach * uy
        for k, (x0, y0, x1, y1) in enumerate(self.geometry.drivable):
            if x0 <= x <= x1 and y0 <= y <= y1:
                return k
        return None

    def _overlaps_victim(self, slot: Slot, parked: str, victim_corners: np.ndarray) -> bool:
        yaw = slot.yaw if parked == "forward" else slot.yaw + math.pi
        grow = 2 * self.clearance
        a = rect_corners(slot.cx, slot.cy, yaw, self.vehicle.length_m + grow, self.vehicle.width_m + grow)
        return bool(polygons_overlap(a, victim_corners[None]).any())

    def _room(self, slot: Slot, direction: float) -> bool:
        """Whether the turn towards ``direction`` ends with A inside the walls (backing out swings it the other
        way by the turn radius, pulling out forward this way)."""
        shift = self.turn_radius_m * (-direction if self.reverse_out else direction)
        x = slot.cx + shift
        half = 0.5 * self.vehicle.length_m + self.clearance
        return half <= x <= self.geometry.width_m - half

    # --- driving ------------------------------------------------------------------------------------
    def action(self, pose: tuple[float, float, float], speed: float, victim_corners: np.ndarray,
               time: float) -> np.ndarray:
        """A's action (throttle, steer, brake, reverse) in the scene's Box(-1, 1, (4,)) for the next decision."""
        assert self.slot is not None, "plan() first"
        x, y, yaw = pose
        slot = self.slot
        if self.phase == WAIT and time >= self.delay_s:
            self.phase = OUT
        if self.phase == OUT:
            out = -(x - slot.cx) * math.cos(slot.yaw) - (y - slot.cy) * math.sin(slot.yaw)  # towards the aisle
            if out >= 0.5 * (slot.length + self.vehicle.length_m):  # its whole length past the opening line
                self.phase = TURN
        error = _wrap(self.heading - yaw)
        if self.phase == TURN and abs(error) <= self._turn_per_decision:
            self.phase = STOP if self.reverse_out else DRIVE
        if self.phase == STOP and speed == 0.0:
            self.phase = DRIVE
        if self.phase == DRIVE and (x - self.row_end) * self.direction >= 0.0:
            self.phase = DONE

        reverse = self.reverse_out and self.phase in (OUT, TURN)
        steer = 0.0
        if self.phase == TURN:
            steer = math.copysign(1.0, error) * (-1.0 if reverse else 1.0)
        elif self.phase == DRIVE:  # the small-angle steer that removes the heading error in one decision
            wanted = error * self.vehicle.wheelbase_m / (self.config.speed_mps * self.dt)
            steer = min(max(wanted / math.radians(self.vehicle.max_steer_deg), -1.0), 1.0)
        moving = self.phase in (OUT, TURN, DRIVE) and not self._yields(pose, steer, reverse, victim_corners)
        target = self.config.speed_mps if moving else 0.0
        v = abs(speed)
        throttle = min(max((target - v) / (self.vehicle.max_accel_mps2 * self.dt), 0.0), 1.0)
        brake = 1.0 if target == 0.0 else min(max((v - target) / (self.vehicle.max_brake_mps2 * self.dt), 0.0), 1.0)
        return np.array([throttle, steer, brake, 1.0 if reverse else -1.0], dtype=np.float32)

    def _yields(self, pose: tuple[float, float, float], steer: float, reverse: bool,
                victim_corners: np.ndarray) -> bool:
        """Whether A's outline, driven ``yield_gap_m`` further along its present arc, would touch V's."""
        gap = self.config.yield_gap_m
        if gap is None:
            return False
        v = self.vehicle
        x, y, yaw = pose
        beta = math.atan(v.rear_axle_to_cg_m / v.wheelbase_m * math.tan(steer * math.radians(v.max_steer_deg)))
        step = (-gap if reverse else gap) / _SWEEP_STEPS
        for _ in range(_SWEEP_STEPS):
            heading = yaw + beta + 0.5 * step * math.sin(beta) / v.rear_axle_to_cg_m  # the chord, as Eq. 4.1's tick
            x, y = x + step * math.cos(heading), y + step * math.sin(heading)
            yaw += step * math.sin(beta) / v.rear_axle_to_cg_m
            if polygons_overlap(rect_corners(x, y, yaw, v.length_m, v.width_m), victim_corners[None]).any():
                return True
        return False


__all__ = ["PARKED", "SCRIPT_OPTIONS", "LeaveSlotDriver"]
