"""The adversary's reward (Eqs. 5.2-5.6) and the region Ar_T it is kept out of; every term reported.

R_A = -R_V + ω (R_r + R_s) for RAFT; the baseline drops both regularisation terms, the ablations one of them
(``parking.adversarial.config.REWARD_VARIANTS``). The components are reported as they enter the sum, so they
add up to R_A: ``victim`` = -R_V, ``collision`` = ω·R_r, ``region`` = ω·R_s (0 where the variant drops it).
"""

from __future__ import annotations

import math

import numpy as np

from parking.adversarial.config import AdversarialParkingConfig
from parking.geometry import rect_corners
from parking.layouts import Slot

ADVERSARY_REWARD_COMPONENTS: tuple[str, ...] = ("victim", "collision", "region")


class TargetRegion:
    """Ar_T (Eq. 5.6, Fig. 5.3): the target slot and ``region_aisle_m`` of aisle in front of its opening,
    ``region_width_m`` wide and centred on the slot; it moves with the target from episode to episode."""

    def __init__(self, config: AdversarialParkingConfig) -> None:
        self.aisle = config.region_aisle_m
        self.width = config.region_width_m
        self.cx = self.cy = self.yaw = self.length = 0.0

    def place(self, slot: Slot) -> None:
        """Around ``slot`` (its ``yaw`` points from the opening into the slot, so the aisle lies behind it)."""
        ux, uy = math.cos(slot.yaw), math.sin(slot.yaw)
        self.length = slot.length + self.aisle
        self.cx, self.cy = slot.cx - 0.5 * self.aisle * ux, slot.cy - 0.5 * self.aisle * uy
        self.yaw = slot.yaw
        self._c, self._s = ux, uy

    def contains(self, x: float, y: float) -> bool:
        """Whether the point (A's centre) lies in the region (boundary included)."""
        dx, dy = x - self.cx, y - self.cy
        lon = self._c * dx + self._s * dy
        lat = -self._s * dx + self._c * dy
        return abs(lon) <= 0.5 * self.length and abs(lat) <= 0.5 * self.width

    @property
    def corners(self) -> np.ndarray:
        """The rectangle (4, 2), for drawing."""
        return rect_corners(self.cx, self.cy, self.yaw, self.length, self.width)


class AdversaryReward:
    """R_A of the config's variant: -R_V, and ω·R_r on each decision with a contact of A (with a wall, a parked
    car or V), ω·R_s on each decision A's centre is in Ar_T."""

    def __init__(self, config: AdversarialParkingConfig) -> None:
        self.omega = config.omega
        self.with_collision, self.with_region = config.regularisation
        self.collision_penalty = config.collision_penalty
        self.region_penalty = config.region_penalty

    def components(self, victim_reward: float, collided: bool, in_region: bool) -> dict[str, float]:
        return {
            "victim": -float(victim_reward),  # Eq. 5.2
            "collision": -self.omega * self.collision_penalty if collided and self.with_collision else 0.0,  # 5.5
            "region": -self.omega * self.region_penalty if in_region and self.with_region else 0.0,  # Eq. 5.6
        }

    @staticmethod
    def total(components: dict[str, float]) -> float:
        return components["victim"] + components["collision"] + components["region"]
