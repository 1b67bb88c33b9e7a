"""The garage of thesis §4.1.1 (Fig. 4.6): ten walled lots along a two-way corridor, one lot open per episode.

Coordinates as in ``parking.layouts``: metres, x along the corridor, y across it, origin at the lower-left inner
corner of the outer walls; a lot's ``yaw`` is the heading of a car driving nose-in (from the corridor into it).

Geometry decisions where §4.1.1 gives only totals ("ten parking lots in a 400 m² area", "each lot, 5.3 x 3.5 m
in size, is delimited by walls", "the central corridor, which is drivable in both directions, is 20 x 8 m"):

* five lots on each side of the corridor, their 3.5 m sides along it, so the inner area is 20 m x (8 + 2 x 5.3)
  m = 372 m²; with the 0.5 m outer walls the garage covers 21 x 19.6 = 412 m², the thesis's ~400 m².
* the 20 - 5 x 3.5 = 2.5 m a row leaves is split into 6 equal side walls (0.42 m each, the end ones against the
  outer wall), so every lot is walled on three sides.
* a closed lot has a door: a 0.2 m box across its opening, inside the lot, so the corridor stays 8 m wide.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from parking.errors import ParkingConfigError
from parking.geometry import rect_corners
from parking.layouts import WALL_THICKNESS_M, LayoutGeometry, Slot, _walls


@dataclass(frozen=True)
class GarageConfig:
    """Garage geometry and which lot the one-lot stage trains on (§4.1.1)."""

    lot_length_m: float = 5.3  # §4.1.1: "each lot, 5.3 x 3.5 m in size"
    lot_width_m: float = 3.5  # §4.1.1
    corridor_length_m: float = 20.0  # §4.1.1: "the central corridor ... is 20 x 8 m"
    corridor_width_m: float = 8.0  # §4.1.1
    lots_per_side: int = 5  # §4.1.1: ten lots; five a side is the arrangement that fits the 20 m corridor
    door_thickness_m: float = 0.2  # design choice: a thin door inside the lot, the corridor keeps its 8 m
    # Design choice: §4.1.1 subexperiment 1 trains on "a single target lot" without saying which; lot 2 is the
    # middle one of the south row, so neither end wall is beside it.
    training_lot: int = 2

    @property
    def n_lots(self) -> int:
        """Lots in the garage (§4.1.1: ten)."""
        return 2 * self.lots_per_side

    def validate(self) -> None:
        """Refuse a garage whose lots do not fit along the corridor or a training lot that does not exist."""
        for name in ("lot_length_m", "lot_width_m", "corridor_length_m", "corridor_width_m", "door_thickness_m"):
            if not getattr(self, name) > 0:
                raise ParkingConfigError(f"garage.{name} must be > 0, got {getattr(self, name)!r}")
        if self.lots_per_side < 1 or self.lots_per_side * self.lot_width_m >= self.corridor_length_m:
            raise ParkingConfigError(f"garage: {self.lots_per_side} lots of {self.lot_width_m} m do not fit along a "
                                     f"{self.corridor_length_m} m corridor with walls between them")
        if self.door_thickness_m >= self.lot_length_m:
            raise ParkingConfigError("garage.door_thickness_m must be less than garage.lot_length_m")
        if not 0 <= self.training_lot < self.n_lots:
            raise ParkingConfigError(f"garage.training_lot must be in [0, {self.n_lots - 1}], got {self.training_lot}")


def _box(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
    """An axis-aligned box's corners in the order ``layouts._walls`` uses."""
    return [(x0, y1), (x0, y0), (x1, y0), (x1, y1)]


@functools.cache
def garage_geometry(cfg: GarageConfig = GarageConfig()) -> LayoutGeometry:
    """Outer walls, the lots' side walls, the 10 lots (``slots``) and the corridor (``drivable``)."""
    cfg.validate()
    width = cfg.corridor_length_m
    depth = cfg.lot_length_m
    height = cfg.corridor_width_m + 2 * depth
    n = cfg.lots_per_side
    gap = (width - n * cfg.lot_width_m) / (n + 1)  # side-wall thickness, see module docstring
    walls = [*_walls(width, height)]
    slots = []
    for row, (y0, yaw) in enumerate(((0.0, -0.5 * math.pi), (height - depth, 0.5 * math.pi))):
        for k in range(n + 1):
            x0 = k * (gap + cfg.lot_width_m)
            walls.append(np.array(_box(x0, y0, x0 + gap, y0 + depth)))
        for i in range(n):
            cx = gap + 0.5 * cfg.lot_width_m + i * (gap + cfg.lot_width_m)
            slots.append(Slot(row * n + i, cx, y0 + 0.5 * depth, yaw, depth, cfg.lot_width_m))
    corridor = ((0.0, depth, width, depth + cfg.corridor_width_m),)
    return LayoutGeometry("garage", width, height, np.array(walls, dtype=np.float64), tuple(slots), corridor)


def door_corners(geom: LayoutGeometry, cfg: GarageConfig, lots: tuple[int, ...]) -> np.ndarray:
    """The doors (N, 4, 2) of the given (closed) lots: a box across each lot's opening, inside the lot."""
    if not lots:
        return np.zeros((0, 4, 2))
    t = cfg.door_thickness_m
    doors = []
    for i in lots:
        s = geom.slots[i]
        # The opening is the lot's side towards the corridor, half a lot length back against the nose-in heading.
        back = 0.5 * s.length - 0.5 * t
        doors.append(rect_corners(s.cx - back * math.cos(s.yaw), s.cy - back * math.sin(s.yaw), s.yaw, t, s.width))
    return np.array(doors, dtype=np.float64)


__all__ = ["WALL_THICKNESS_M", "GarageConfig", "door_corners", "garage_geometry"]
