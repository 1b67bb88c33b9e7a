"""The random-obstacles scene of thesis §4.1.1 (Fig. 4.9, Table 4.5): an 80 x 80 m walled area, a random start
and target, and 0-6 boxes placed between them as the difficulty level says.

Table 4.5's levels, keyed here by their number of obstacles (the count Tables 4.7-4.10 name them by):

====  ===========  ==============================================================================
key   Table 4.5    placement
====  ===========  ==============================================================================
0     level 1      no obstacles
1     level 2      one obstacle midway between the start and the target
3     level 3      level 2 plus two obstacles on its sides
4     level 4      level 3 plus one obstacle in a second series, nearer the target
5     level 5      level 3 plus two obstacles in the second series
6     level 6      level 3 plus three obstacles in the second series
====  ===========  ==============================================================================

(§4.1.1's text says "between 3 and 9" obstacles; Table 4.5 and Tables 4.7-4.10 stop at 6, which we follow.)
Sizes and offsets the thesis does not give are design choices, stated at each field of :class:`ObstacleFieldConfig`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from parking.config import VehicleConfig
from parking.errors import ParkingConfigError
from parking.geometry import polygons_overlap, rect_corners
from parking.layouts import LayoutGeometry, _walls


@dataclass(frozen=True)
class ObstacleLevel:
    """One difficulty level of Table 4.5: lateral offsets [m] of the obstacles of each series."""

    table_level: int  # the level's number in Table 4.5
    first_series: tuple[float, ...]  # offsets across the start-target line, at first_series_at of the way
    second_series: tuple[float, ...]  # the same at second_series_at, "closer to the target" (§4.1.1)
    description: str

    @property
    def n_obstacles(self) -> int:
        """Obstacles this level places."""
        return len(self.first_series) + len(self.second_series)


_SIDE = 7.0  # design choice: side obstacles 7 m off the line leave >= 2.5 m (> the 1.90 m car) between boxes
OBSTACLE_LEVELS: dict[int, ObstacleLevel] = {
    0: ObstacleLevel(1, (), (), "no obstacles"),
    1: ObstacleLevel(2, (0.0,), (), "one obstacle midway between the spawning point and the target"),
    3: ObstacleLevel(3, (-_SIDE, 0.0, _SIDE), (), "like level 2 with two additional obstacles on the sides"),
    4: ObstacleLevel(4, (-_SIDE, 0.0, _SIDE), (0.0,), "like level 3 with one obstacle in a second series"),
    # design choice: two obstacles of the second series either side of the line, staggered against the first's
    5: ObstacleLevel(5, (-_SIDE, 0.0, _SIDE), (-0.5 * _SIDE, 0.5 * _SIDE),
                     "like level 3 with two obstacles in a second series"),
    6: ObstacleLevel(6, (-_SIDE, 0.0, _SIDE), (-_SIDE, 0.0, _SIDE),
                     "like level 3 with three obstacles in a second series"),
}
FINAL_LEVEL = 6  # Table 4.5's last level (6 obstacles)


def check_level(level: int) -> None:
    """Raise a ParkingConfigError naming the valid levels unless ``level`` is one of ``OBSTACLE_LEVELS``."""
    if isinstance(level, bool) or not isinstance(level, int) or level not in OBSTACLE_LEVELS:
        valid = ", ".join(str(k) for k in OBSTACLE_LEVELS)
        raise ParkingConfigError(f"unknown obstacle level {level!r} (its number of obstacles, Table 4.5); "
                                 f"valid options: {valid}")


@dataclass(frozen=True)
class ObstacleFieldConfig:
    """The obstacle area, target and obstacle placement (§4.1.1)."""

    size_m: float = 80.0  # §4.1.1: "a target random position in an 80 x 80 m space"
    # Design choice: §4.1.1 wants "longer origin-destination distances" than the garage's (< 25 m); 30 m also
    # keeps the second series >= 7.5 m from the target.
    min_start_target_m: float = 30.0
    # Design choice: start and target at least this far from the walls, so the side obstacles fit inside.
    edge_margin_m: float = 8.0
    # Design choice: the target is a point; reached when the car's centre comes this close (about the lateral
    # slack a 1.90 m car has in a 3.5 m garage lot, §4.1.1).
    target_radius_m: float = 1.0
    obstacle_length_m: float = 4.0  # design choice: car-sized boxes (the thesis shows shapes, gives no size)
    obstacle_width_m: float = 2.0  # design choice, see above
    first_series_at: float = 0.5  # Table 4.5: "midway between the spawning point and the target"
    second_series_at: float = 0.75  # design choice for "closer to the target" (§4.1.1)

    def validate(self) -> None:
        """Refuse sizes that leave no room for a start, a target and the obstacles between them."""
        for name in ("size_m", "min_start_target_m", "target_radius_m", "obstacle_length_m", "obstacle_width_m"):
            if not getattr(self, name) > 0:
                raise ParkingConfigError(f"obstacles.{name} must be > 0, got {getattr(self, name)!r}")
        span = self.size_m - 2 * self.edge_margin_m
        if self.edge_margin_m < 0 or span * math.sqrt(2) <= self.min_start_target_m:
            raise ParkingConfigError("obstacles: the area inside obstacles.edge_margin_m cannot hold a start and a "
                                     "target obstacles.min_start_target_m apart")
        if not 0 < self.first_series_at < self.second_series_at < 1:
            raise ParkingConfigError("obstacles: need 0 < first_series_at < second_series_at < 1")


@functools.cache
def field_geometry(cfg: ObstacleFieldConfig = ObstacleFieldConfig()) -> LayoutGeometry:
    """The walled empty square (no lots; the per-episode obstacles come from :func:`sample_obstacle_scene`)."""
    cfg.validate()
    s = cfg.size_m
    return LayoutGeometry("obstacles", s, s, _walls(s, s), (), ((0.0, 0.0, s, s),))


@dataclass(frozen=True)
class ObstacleScene:
    """One episode: start pose, target point and the obstacle boxes."""

    ego_pose: tuple[float, float, float]
    target: tuple[float, float]
    obstacles: np.ndarray  # (N, 4, 2)


_MAX_TRIES = 1000


def target_zone(cfg: ObstacleFieldConfig, target: tuple[float, float], vehicle: VehicleConfig) -> np.ndarray:
    """The square around the target an obstacle must stay out of: the car, any heading, on the target's rim."""
    half = cfg.target_radius_m + 0.5 * math.hypot(vehicle.length_m, vehicle.width_m)
    return rect_corners(target[0], target[1], 0.0, 2 * half, 2 * half)


def sample_obstacle_scene(cfg: ObstacleFieldConfig, level: int, rng: np.random.Generator, vehicle: VehicleConfig,
                          clearance: float) -> ObstacleScene:
    """Draw start, target and the level's obstacles (Table 4.5), rejection-sampled: no obstacle overlaps the
    start (grown by ``clearance``), the target zone (:func:`target_zone`), another obstacle or the walls."""
    check_level(level)
    spec = OBSTACLE_LEVELS[level]
    lo, hi = cfg.edge_margin_m, cfg.size_m - cfg.edge_margin_m
    for _ in range(_MAX_TRIES):
        sx, sy = (float(v) for v in rng.uniform(lo, hi, 2))
        yaw = float(rng.uniform(-math.pi, math.pi))  # §4.1.1: random start position and orientation
        tx, ty = (float(v) for v in rng.uniform(lo, hi, 2))
        length = math.hypot(tx - sx, ty - sy)
        if length < cfg.min_start_target_m:
            continue
        ux, uy = (tx - sx) / length, (ty - sy) / length
        boxes = []
        for at, offsets in ((cfg.first_series_at, spec.first_series), (cfg.second_series_at, spec.second_series)):
            for off in offsets:
                cx, cy = sx + at * (tx - sx) - off * uy, sy + at * (ty - sy) + off * ux
                # §4.1.1: "each obstacle is placed between the starting position of the agent and the goal, with
                # a random orientation"
                boxes.append(rect_corners(cx, cy, float(rng.uniform(0.0, math.pi)), cfg.obstacle_length_m,
                                          cfg.obstacle_width_m))
        obstacles = np.array(boxes, dtype=np.float64).reshape(-1, 4, 2)
        if _placement_ok(cfg, obstacles, (sx, sy, yaw), (tx, ty), vehicle, clearance):
            return ObstacleScene((sx, sy, yaw), (tx, ty), obstacles)
    raise RuntimeError(f"no obstacle scene found in {_MAX_TRIES} tries (level {level})")


def _placement_ok(cfg: ObstacleFieldConfig, obstacles: np.ndarray, start: tuple[float, float, float],
                  target: tuple[float, float], vehicle: VehicleConfig, clearance: float) -> bool:
    if len(obstacles) == 0:
        return True
    if obstacles.min() <= 0.0 or obstacles.max() >= cfg.size_m:
        return False
    x, y, yaw = start
    ego = rect_corners(x, y, yaw, vehicle.length_m + 2 * clearance, vehicle.width_m + 2 * clearance)
    if polygons_overlap(ego, obstacles).any() or polygons_overlap(target_zone(cfg, target, vehicle), obstacles).any():
        return False
    return not any(polygons_overlap(obstacles[i], obstacles[i + 1:]).any() for i in range(len(obstacles) - 1))


__all__ = ["FINAL_LEVEL", "OBSTACLE_LEVELS", "ObstacleFieldConfig", "ObstacleLevel", "ObstacleScene",
           "check_level", "field_geometry", "sample_obstacle_scene", "target_zone"]
