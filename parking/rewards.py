"""The parking reward of Table 4.11 (+ §4.3.1's parallel terms and the optional ones), term by term.

Every decision reports each of ``REWARD_COMPONENTS`` in ``info["reward_components"]`` and the reward is their
sum, in that order (the order fixes the floating-point sum). The dense terms are charged on the pose after the
decision, the sparse ones on its termination reason (``parking.termination``).
"""

from __future__ import annotations

import math

from parking.config import ParkingEnvConfig
from parking.geometry import wrap_angle
from parking.guidance import PathGuide
from parking.layouts import LayoutGeometry

REWARD_COMPONENTS: tuple[str, ...] = ("distance", "heading", "collision", "goal", "alignment", "far_side",
                                      "forward_pass", "clearance", "assist")


class ParkingReward:
    """The terms of ``REWARD_COMPONENTS`` for one env; ``reset`` at each episode (it keeps forward-pass progress)."""

    def __init__(self, config: ParkingEnvConfig, geometry: LayoutGeometry) -> None:
        self.config = config
        self.rw = config.reward
        self.rules = config.layout_rules
        self._path_reward = self.rw.guidance == "free_space_path"
        self._dist_scale = self.rw.distance_scale_m or geometry.diagonal_m
        self._max_pass_step = config.vehicle.max_speed_mps * config.sim.decision_dt  # most progress per decision
        self._max_steps = config.sim.max_episode_steps
        self._brake_penalty = config.assist.brake_penalty
        self._tx = self._ty = 0.0
        self._guide: PathGuide | None = None
        self._best_pass = 0.0
        self.collision_penalty = 0.0

    def reset(self, target: tuple[float, float], guide: PathGuide | None, collision_penalty: float) -> None:
        """A new episode: the target centre, its route (``reward.guidance``) and the phase's collision penalty."""
        self._tx, self._ty = target
        self._guide = guide
        self.collision_penalty = collision_penalty
        self._best_pass = 0.0

    def guidance(self, x: float, y: float) -> tuple[float, float, float]:
        """(distance [m], dx, dy): to the target in a straight line, or along the free-space route and towards
        its point ahead (``reward.guidance="free_space_path"``, not in the thesis)."""
        if self._path_reward:
            assert self._guide is not None  # built by the env whenever the route is used
            dist, ax, ay = self._guide.query(x, y)
            return dist, ax - x, ay - y
        dx, dy = self._tx - x, self._ty - y
        return math.hypot(dx, dy), dx, dy

    def distance(self, dist: float) -> float:
        """Table 4.11 distance, dense, in [-0.1, 0]: -weight * min(d / scale, 1)."""
        return -self.rw.distance_weight * min(dist / self._dist_scale, 1.0)

    def heading(self, dist: float, dx: float, dy: float, yaw: float) -> float:
        """Table 4.11 heading, dense, in [-0.1, 0]: the angle between the heading and the way to the target / π;
        0 within ``heading_min_distance_m``, where that way is undefined."""
        rw = self.rw
        if dist <= rw.heading_min_distance_m:
            return 0.0
        ang = abs(wrap_angle(math.atan2(dy, dx) - yaw))
        if rw.heading_symmetric and ang > 0.5 * math.pi:
            ang = math.pi - ang
        return -rw.heading_weight * ang / math.pi

    def collision(self, contact: bool) -> float:
        """Table 4.11 collision: -the phase's penalty on a decision with a contact (§4.2.1 phases)."""
        return -self.collision_penalty if contact and self.collision_penalty else 0.0

    def goal(self, reason: str | None) -> float:
        """Table 4.11 goal, sparse, 15 on success; 0 on a misaligned arrival (§4.3.1: the goal is nullified)."""
        return self.rw.goal_reward if reason == "success" else 0.0

    def alignment(self, reason: str | None, align_deg: float) -> float:
        """Table 4.11 alignment, sparse, on arrival: 10 at 0° falling linearly to 0 at ``alignment_zero_error_deg``."""
        if reason not in ("success", "misaligned_arrival"):
            return 0.0
        return self.rw.alignment_reward * max(0.0, 1.0 - align_deg / self.rw.alignment_zero_error_deg)

    def far_side(self, reason: str | None) -> float:
        """§4.3.1 far side (parallel), sparse: -penalty on leaving past the far-side line."""
        return -self.rw.far_side_penalty if reason == "far_side" else 0.0

    def forward_pass(self, x: float, spawn_side: int, speed: float, reason: str | None) -> float:
        """§4.3.1 forward pass (parallel), dense, in [0, 0.1]: new progress forward past the slot centre, within
        ``rules.forward_pass_zone_m``, over the most one decision can make; only while the episode goes on."""
        zone = self.rules.forward_pass_zone_m
        if spawn_side == 0 or reason is not None or zone is None:
            return 0.0
        progress = -spawn_side * (x - self._tx)  # distance past the target centre, towards the far side
        if progress > 0.0 and speed > 0.0:
            best = min(progress, zone)
            if best > self._best_pass:
                r = self.rw.forward_pass_weight * min((best - self._best_pass) / self._max_pass_step, 1.0)
                self._best_pass = best
                return r
        return 0.0

    def clearance(self, clearance_m: float) -> float:
        """Not in the thesis (``reward.clearance_weight``, default 0): dense, in [-weight, 0], rising as the
        nearest lidar hit comes within ``clearance_margin_m`` of the ego's outline."""
        rw = self.rw
        if rw.clearance_weight and clearance_m < rw.clearance_margin_m:
            return -rw.clearance_weight * min(1.0 - clearance_m / rw.clearance_margin_m, 1.0)
        return 0.0

    def assist(self, assisted: bool) -> float:
        """Not in the thesis: -``assist.brake_penalty`` on a decision the brake assist braked or steered."""
        return -self._brake_penalty if assisted and self._brake_penalty else 0.0

    def components(self, x: float, yaw: float, dist: float, dx: float, dy: float, contact: bool,
                   reason: str | None, align_deg: float, spawn_side: int, speed: float, clearance_m: float,
                   assisted: bool, steps: int) -> dict[str, float]:
        """Every term of ``REWARD_COMPONENTS`` for one decision (``reason`` before any timeout; ``steps`` so far).

        With ``reward.charge_dense_after_failure`` (not in the thesis) a terminal collision or far-side exit also
        carries this decision's distance + heading penalty for each remaining decision, so ending early never pays.
        """
        r_distance = self.distance(dist)
        r_heading = self.heading(dist, dx, dy, yaw)
        r_collision = self.collision(contact)
        r_goal = r_align = r_far = 0.0  # sparse: only a decision that ends the episode can earn them
        if reason is not None:
            r_goal, r_align, r_far = self.goal(reason), self.alignment(reason, align_deg), self.far_side(reason)
            if self.rw.charge_dense_after_failure and reason in ("collision", "far_side"):
                rest = (r_distance + r_heading) * (self._max_steps - steps)
                if reason == "collision":
                    r_collision += rest
                else:
                    r_far += rest
        return {"distance": r_distance, "heading": r_heading, "collision": r_collision, "goal": r_goal,
                "alignment": r_align, "far_side": r_far,
                "forward_pass": self.forward_pass(x, spawn_side, speed, reason),
                "clearance": self.clearance(clearance_m), "assist": self.assist(assisted)}


def total(c: dict[str, float]) -> float:
    """The reward: the components summed in ``REWARD_COMPONENTS`` order (as the env always has)."""
    return (c["distance"] + c["heading"] + c["collision"] + c["goal"] + c["alignment"] + c["far_side"]
            + c["forward_pass"] + c["clearance"] + c["assist"])
