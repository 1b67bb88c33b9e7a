"""The victim V: the single-agent :class:`~parking.env.ParkingEnv`, its car sharing the space with A (§5.2).

V's step *is* ``ParkingEnv.step`` (action, brake assist, physics, reward of Table 4.11, observation, info), so
the committed perpendicular agents act here unchanged and R_V is the single-agent reward, bit for bit the same
code. Three pieces are swapped for two-car ones after construction:

- ``sim``: a :class:`~parking.adversarial.sim.TwoCarSim`, which ticks A with V;
- ``lidar``: V's lidar also sees A's outline where it is at the scan (:class:`SceneLidar`);
- ``assist`` (if on): the brake assist also checks V's predicted motion against A's present outline
  (:class:`SceneAssist`; A's own motion is not predicted).

The free-space route (``reward.guidance``, ``obs.path_ahead``) stays a map of the static lot: A is not on it.
A first contact with A is reported as ``collision_object`` "adversary".
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from parking.adversarial.sim import TwoCarSim
from parking.brake_assist import BrakeAssist
from parking.config import ParkingEnvConfig
from parking.env import ParkingEnv
from parking.lidar import Lidar

ADVERSARY_OBJECT = "adversary"  # collision_object of a first contact with A (besides parking.env.COLLISION_OBJECTS)


class SceneLidar:
    """A :class:`~parking.lidar.Lidar` of the static lot plus A's outline, read from the sim at each scan.

    A's four edges are intersected with every ray directly (the same ray-segment equations as ``Lidar``): it
    moves every scan, so ``Lidar``'s per-cell cache of candidate segments would be rebuilt each time.
    """

    def __init__(self, static: Lidar, sim: TwoCarSim) -> None:
        self.static = static
        self.sim = sim
        self.n_rays, self.range_m, self.angles = static.n_rays, static.range_m, static.angles
        v = sim.vehicle
        self._reach = static.range_m + 0.5 * math.hypot(v.length_m, v.width_m)

    def set_polygons(self, polygons: np.ndarray) -> None:
        """The static obstacles (walls and parked cars) of this episode."""
        self.static.set_polygons(polygons)

    def scan(self, x: float, y: float, yaw: float) -> np.ndarray:
        """Distances [m] along each ray to the nearest wall, parked car or A."""
        out = self.static.scan(x, y, yaw)
        ax, ay, _ = self.sim.other.pose
        if math.hypot(ax - x, ay - y) <= self._reach:
            np.minimum(out, self._polygon_hits(x, y, yaw, self.sim.other.corners()), out=out)
        return out

    def _polygon_hits(self, x: float, y: float, yaw: float, corners: np.ndarray) -> np.ndarray:
        """Distance along each ray from (x, y) to a closed polygon's edges (K, 2); the range where none is hit."""
        ang = self.angles + yaw
        dx, dy = np.cos(ang)[:, None], np.sin(ang)[:, None]  # (N, 1)
        e = np.concatenate((corners[1:], corners[:1])) - corners  # edge vectors (K, 2) (np.roll, cheaper)
        wx, wy = corners[:, 0] - x, corners[:, 1] - y  # edge starts relative to the sensor
        cross = dx * e[:, 1] - dy * e[:, 0]  # d x e (N, K)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (wx * e[:, 1] - wy * e[:, 0]) / cross  # ray s + t d meets segment a + u e
            u = (wx * dy - wy * dx) / cross
        hit = (cross != 0.0) & (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
        return np.minimum(np.where(hit, t, self.range_m).min(axis=1), self.range_m)


class SceneAssist:
    """The brake assist of the static lot, and the same check against A's outline at the decision."""

    def __init__(self, static: BrakeAssist, sim: TwoCarSim, margin_m: float) -> None:
        self.static = static
        self.sim = sim
        v = sim.vehicle
        self._car = BrakeAssist(v.length_m, v.width_m, margin_m)  # A's outline alone
        self._both = BrakeAssist(v.length_m, v.width_m, margin_m)  # the lot's obstacles and A's outline
        # Beyond V's travel + this of V's position, A cannot bring any predicted outline within the margin on
        # the separating-axis test: along one of A's two axes the centres are >= 1/sqrt(2) of their distance
        # apart, and each outline reaches at most its half diagonal (the two sum to hypot(length, width)).
        self._clear_beyond = math.sqrt(2.0) * (math.hypot(v.length_m, v.width_m) + margin_m)
        self._car_at: tuple[float, float, float] | None = None  # A's pose its outline was last set at

    def set_obstacles(self, polygons: np.ndarray) -> None:
        self.static.set_obstacles(polygons)
        self._car_at = None

    def must_brake(self, current: tuple[float, float, float], predicted: np.ndarray) -> bool:
        return self.must_brake_each(current, (predicted,))[0]

    def must_brake_each(self, current: tuple[float, float, float], predictions: Sequence[np.ndarray]) -> list[bool]:
        """The static check, joined by A's outline where A is within reach of one of the commands."""
        if not any(self._car_in_reach(current, p) for p in predictions):
            return self.static.must_brake_each(current, predictions)
        return self._both.must_brake_each(current, predictions)

    def _car_in_reach(self, current: tuple[float, float, float], predicted: np.ndarray) -> bool:
        """Whether A is near enough that the predicted poses could bring V's grown outline onto A's (the joined
        obstacles are then set, once per A pose)."""
        if not len(predicted):
            return False
        other = self.sim.other.pose
        travel = math.sqrt(float(((predicted[:, :2] - current[:2]) ** 2).sum(axis=1).max()))
        if math.hypot(other[0] - current[0], other[1] - current[1]) > travel + self._clear_beyond:
            return False  # the check would find every gap to A above the margin
        if other != self._car_at:  # A stands still while one decision's command and fallbacks are checked
            self._car.set_obstacles(self.sim.other.corners()[None])
            self._both.set_union(self.static, self._car)
            self._car_at = other
        return True


class VictimParkingEnv(ParkingEnv):
    """``ParkingEnv`` on the two-car simulator; see the module docstring. Built from V's full config."""

    def __init__(self, config: ParkingEnvConfig, render_mode: str | None = None) -> None:
        super().__init__(config=config, render_mode=render_mode)
        cfg = self.config
        self.sim = TwoCarSim(cfg.vehicle, cfg.sim, self.geometry.walls)
        self.lidar = SceneLidar(self.lidar, self.sim)
        if self.assist is not None:
            self.assist = SceneAssist(self.assist, self.sim, cfg.assist.margin_m)

    def _contacted_object(self) -> str:
        if self.sim.ego.contact_shape is self.sim.other.shape:
            return ADVERSARY_OBJECT
        return super()._contacted_object()
