"""Behavior executor: turns the decision maker's action into TraCI speed and lane commands (§3.1.3).

The maneuvers model ADAS (§3.1.3): keep lane is ACC, which keeps the time headway behind the lane's leader
(with no leader it is cruise control at max speed); overtake changes left when a leader is ahead and
otherwise is ACC as well (or, with ``ego.overtake_control = "cruise"``, holds max speed following nobody);
the lane changes of overtake and rightmost start only when the lane-change assist accepts the target
lane's gaps (``ego.lane_change_assist`` off: neither, as in the thesis's BE; "rightmost": only rightmost's),
and while the ego crosses over to the right the ACC also minds the target lane's leader. How picky the assist
is depends on the style (``STYLE_EXECUTORS``, §3.1.3). The low-level actions have none of this: they are the
unassisted baseline.

The agent decides at 1 Hz; the executor runs the chosen behavior every simulation step (5 Hz) until a
different action is chosen, like the thesis's loop of Fig. 3.3. Speeds are commanded with
``setSpeed(v + a·dt)`` under speed mode 0, so the acceleration is exactly the bounded command and SUMO adds
no safety of its own (a bad decision can collide); lanes with ``changeLane`` under lane-change mode 0,
executed over ``--lanechange.duration`` seconds.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Any

import libsumo

from toolkit.highway.config import HighwayConfig
from toolkit.highway.simulation import EGO_ID, fast

NPV_DECEL = 4.5  # [m/s²] the npv vType's decel (sumo_nets/highway.vtypes.xml)


class Maneuver(IntEnum):
    """The high-level action space of §3.1.3 (Discrete(3))."""

    KEEP_LANE = 0
    OVERTAKE = 1
    RIGHTMOST = 2


class LowLevelAction(IntEnum):
    """highway-env's DiscreteMetaAction order (Discrete(5)), the thesis's low-level baseline [16]."""

    LANE_LEFT = 0
    IDLE = 1
    LANE_RIGHT = 2
    FASTER = 3
    SLOWER = 4


def action_names(actions: str) -> tuple[str, ...]:
    enum = Maneuver if actions == "maneuver" else LowLevelAction
    return tuple(m.name.lower() for m in enum)


class BehaviorExecutor:
    """Runs one maneuver (or low-level action) on one car, one simulation step at a time.

    ``vehicle_id`` is the car it drives: the ego by default; the adversarial scene (ch. 5.1) runs one executor
    per learning-controlled car on one simulation.
    """

    def __init__(self, config: HighwayConfig, vehicle_id: str = EGO_ID) -> None:
        self.config = config
        self.vehicle_id = vehicle_id
        self.ego = config.ego
        self.dt = config.step_length
        self.low_level = config.actions == "low-level"
        self.action = 0
        self.lane_change_until = 0.0
        self.target_speed_index = 0
        executor = config.executor
        self.cruise_overtake = executor.overtake_control == "cruise"
        self.safe_decel = executor.lane_change_safe_decel
        self.undertake = executor.overtake_sides == "both"
        self.assist_overtake = executor.lane_change_assist is True
        self.assist_rightmost = executor.lane_change_assist in (True, "rightmost")

    def reset(self, speed: float) -> None:
        self.take_control()
        self.min_gap = libsumo.vehicle.getMinGap(self.vehicle_id)
        self.action = 0
        self.lane_change_until = -1.0
        self.lane_change_target = -1
        self.rightmost_ready_at = 0.0
        levels = self.ego.low_level_speeds
        self.target_speed_index = min(range(len(levels)), key=lambda i: abs(levels[i] - speed))

    def take_control(self) -> None:
        """Switch SUMO's own speed and lane-change control of the car off (again after a ``loadState``)."""
        libsumo.vehicle.setSpeedMode(self.vehicle_id, 0)
        libsumo.vehicle.setLaneChangeMode(self.vehicle_id, 0)

    def snapshot(self) -> dict[str, Any]:
        """The executor's Python-side state (all immutable values), for rewinding a simulation."""
        return dict(vars(self))

    def restore(self, state: dict[str, Any]) -> None:
        vars(self).update(state)
        self.take_control()

    def set_action(self, action: int, now: float) -> None:
        if self.low_level:
            self._set_low_level(LowLevelAction(action), now)
        elif action == Maneuver.RIGHTMOST and self.action != Maneuver.RIGHTMOST:
            self.rightmost_ready_at = now
        self.action = int(action)

    def apply(self, now: float, speed: float, lane: int) -> None:
        """Issue this simulation step's commands; call right before ``simulationStep``."""
        if self.low_level:
            target = self.ego.low_level_speeds[self.target_speed_index]
            self._command_speed(speed, self.ego.cruise_gain * (target - speed))
            return
        leader = fast.vehicle_getLeader(self.vehicle_id, self.ego.overtake_trigger_distance)
        overtaking = self.action == Maneuver.OVERTAKE
        cruising = overtaking and self.cruise_overtake
        accel = self._cruise(speed) if cruising else self._acc(speed, leader)
        if self._changing(now):
            if lane != self.lane_change_target and not cruising:
                # until the centre crosses over, mind the target lane's leader
                target_leader = self._nearest(self._neighbours(left=self.lane_change_target > lane))
                accel = min(accel, self._acc(speed, target_leader))
        elif overtaking and leader[0]:
            check = self.assist_overtake
            passed_left = lane < self.config.lanes - 1 and self._change_lane(lane + 1, now, check)
            if not passed_left and self.undertake and lane > 0 and self._freer_on_the_right(leader[1]):
                self._change_lane(lane - 1, now, check)
        elif (
            self.action == Maneuver.RIGHTMOST
            and lane > 0
            and now >= self.rightmost_ready_at
            and self._change_lane(lane - 1, now, check=self.assist_rightmost)
        ):
            self.rightmost_ready_at = self.lane_change_until + self.ego.rightmost_wait
        self._command_speed(speed, accel)

    # --- longitudinal control -------------------------------------------------------------------
    def _cruise(self, speed: float) -> float:
        return self.ego.cruise_gain * (self.ego.max_speed - speed)

    def _acc(self, speed: float, leader: tuple[str, float]) -> float:
        """Constant-time-gap ACC: follow a leader at the safe headway, otherwise cruise at max speed.

        Overtake uses it too: with no vehicle ahead it is the thesis's cruise control at max speed.
        """
        accel = self._cruise(speed)
        if leader[0]:
            gap = leader[1] + self.min_gap  # SUMO's gap excludes the ego's minGap
            desired = self.ego.standstill_gap + self.ego.time_headway * speed
            closing = fast.vehicle_getSpeed(leader[0]) - speed
            accel = min(accel, self.ego.acc_gap_gain * (gap - desired) + self.ego.acc_speed_gain * closing)
        return accel

    def _command_speed(self, speed: float, accel: float) -> None:
        accel = min(max(accel, -self.ego.max_decel), self.ego.max_accel)
        new_speed = min(max(speed + accel * self.dt, 0.0), self.ego.max_speed)
        fast.vehicle_setSpeed(self.vehicle_id, new_speed)

    # --- lateral control ------------------------------------------------------------------------
    def _changing(self, now: float) -> bool:
        return now < self.lane_change_until

    def _change_lane(self, target: int, now: float, check: bool) -> bool:
        """Start a lane change; with ``check`` only if the target lane's gaps are acceptable."""
        if not 0 <= target < self.config.lanes:
            return False
        if check and not self._gap_acceptable(left=target > libsumo.vehicle.getLaneIndex(self.vehicle_id)):
            return False
        libsumo.vehicle.changeLane(self.vehicle_id, target, self.ego.lane_change_duration)
        self.lane_change_until = now + self.ego.lane_change_duration
        self.lane_change_target = target
        return True

    def _neighbours(self, left: bool, followers: bool = False) -> tuple[tuple[str, float], ...]:
        veh, vid = libsumo.vehicle, self.vehicle_id
        if followers:
            return veh.getLeftFollowers(vid) if left else veh.getRightFollowers(vid)
        return veh.getLeftLeaders(vid) if left else veh.getRightLeaders(vid)

    def _freer_on_the_right(self, leader_gap: float) -> bool:
        """The right lane's nearest leader is farther ahead than this lane's (or there is none)."""
        right_leader = self._nearest(self._neighbours(left=False))
        return not right_leader[0] or right_leader[1] > leader_gap

    @staticmethod
    def _nearest(vehicles: tuple[tuple[str, float], ...]) -> tuple[str, float]:
        return min(vehicles, key=lambda v: v[1]) if vehicles else ("", -1.0)

    def _gap_acceptance(self, gap: float, speed: float) -> bool:
        return gap >= self.ego.standstill_gap + self.ego.lane_change_headway * speed

    def _safe(self, bumper: float, closing: float, decel: float) -> bool:
        """MOBIL's safety criterion in kinematic form: the rear car closes ``closing`` m/s over a ``bumper`` gap
        and can match speeds braking at most ``min(lane_change_safe_decel, decel)``, keeping the standstill gap."""
        b_safe = self.safe_decel
        if b_safe <= 0 or closing <= 0:
            return True
        return bumper - self.ego.standstill_gap >= closing * closing / (2 * min(b_safe, decel))

    def _gap_acceptable(self, left: bool) -> bool:
        """Lane-change assist: nobody alongside, bumper gaps of at least s0 + T_lc·v, and both the ego behind its
        new leader and (unless ``ego.lane_change_follower_safety`` is off) the new follower behind the ego able to
        brake in time (:meth:`_safe`)."""
        get_speed = libsumo.vehicle.getSpeed
        speed = get_speed(self.vehicle_id)
        for vid, gap in self._neighbours(left):
            bumper = gap + self.min_gap
            closing = speed - get_speed(vid)
            if not (self._gap_acceptance(bumper, speed) and self._safe(bumper, closing, self.ego.max_decel)):
                return False
        for vid, gap in self._neighbours(left, followers=True):
            bumper, follower_speed = gap + libsumo.vehicle.getMinGap(vid), get_speed(vid)
            closing = follower_speed - speed
            if not self._gap_acceptance(bumper, follower_speed):
                return False
            if self.ego.lane_change_follower_safety and not self._safe(bumper, closing, NPV_DECEL):
                return False
        return True

    def _set_low_level(self, action: LowLevelAction, now: float) -> None:
        if action == LowLevelAction.FASTER:
            self.target_speed_index = min(self.target_speed_index + 1, len(self.ego.low_level_speeds) - 1)
        elif action == LowLevelAction.SLOWER:
            self.target_speed_index = max(self.target_speed_index - 1, 0)
        elif action in (LowLevelAction.LANE_LEFT, LowLevelAction.LANE_RIGHT) and not self._changing(now):
            lane = libsumo.vehicle.getLaneIndex(self.vehicle_id)
            self._change_lane(lane + (1 if action == LowLevelAction.LANE_LEFT else -1), now, check=False)
