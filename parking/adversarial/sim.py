"""The pymunk simulator with a second car: the adversary A beside the ego V, in one space (§5.2).

:class:`TwoCarSim` is a :class:`~parking.sim.ParkingSim` with a second :class:`~parking.car.Car`, ``other``
(A; ``ego`` is V): both cars of V's vehicle, driven by the same kinematic bicycle model (Eq. 4.1) and limits,
A by its held command (``set_other_command``). Each tick sets both cars' velocities, steps the space once, and
each car takes the solver's speed back after a contact. Both are dynamic bodies, so they push each other and
stop at walls and parked cars.

Contacts: V touching A counts as V's contact (``ParkingSim.tick`` returns True), and each car then records
the other's shape as its ``contact_shape``. A's contacts are also flagged per decision (``begin_decision``
clears them and A's ``contact_shape``): with a wall or parked car (``other_hit_environment``; which one:
``contacted_npv(sim.other)``) and with V (``other_hit_victim``).

``ParkingEnv.reset`` draws the parked cars, installs them (``set_npvs``), places the ego and then scans its
first lidar frame; ``on_place_ego`` (a callable, set by the scene) runs right after the ego is placed, so A
is spawned where V's first frame already sees it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pymunk

from parking.car import Car
from parking.config import SimConfig, VehicleConfig
from parking.sim import EGO_COLLISION_TYPE, OBSTACLE_COLLISION_TYPE, ParkingSim

OTHER_COLLISION_TYPE = 3
_AWAY = (-200.0, -200.0, 0.0)  # where A waits outside the walls between episodes (the ego waits at -100, -100)


class TwoCarSim(ParkingSim):
    """V (the ego, driven by ``tick``) and A (``other``, driven by ``set_other_command``) in one pymunk space."""

    def __init__(self, vehicle: VehicleConfig, sim: SimConfig, walls: np.ndarray, fast: bool = True) -> None:
        super().__init__(vehicle, sim, walls, fast)
        self._space.on_collision(EGO_COLLISION_TYPE, OTHER_COLLISION_TYPE, pre_solve=self._on_cars)
        self._space.on_collision(OTHER_COLLISION_TYPE, OBSTACLE_COLLISION_TYPE, pre_solve=self._on_other_contact)
        self.other = Car(self._space, vehicle, self.dt, OTHER_COLLISION_TYPE, _AWAY, fast)
        self._command = (0.0, 0.0, 0.0, False)  # A's throttle, steer, brake, reverse
        self.other_hit_environment = False
        self.other_hit_victim = False
        self.on_place_ego: Callable[[], None] | None = None

    def place_ego(self, x: float, y: float, yaw: float, speed: float = 0.0) -> None:
        """The ego as ``ParkingSim.place_ego`` (A moved out of the lot first), then ``on_place_ego``."""
        self.other.place(*_AWAY)
        super().place_ego(x, y, yaw, speed)
        if self.on_place_ego is not None:
            self.on_place_ego()

    def place_other(self, x: float, y: float, yaw: float, speed: float = 0.0) -> None:
        """Put a fresh A at (x, y, yaw), moving at ``speed`` along its heading, its command released."""
        self.other.place(x, y, yaw, speed)
        self._command = (0.0, 0.0, 0.0, False)
        self.begin_decision()

    def set_other_command(self, throttle: float, steer: float, brake: float, reverse: bool) -> None:
        """A's command for the next ticks (``throttle``, ``brake`` in [0, 1], ``steer`` in [-1, 1])."""
        self._command = (float(throttle), float(steer), float(brake), bool(reverse))

    def begin_decision(self) -> None:
        """Clear A's contact flags: they then say what A touched during the decision that follows."""
        self.other_hit_environment = False
        self.other_hit_victim = False
        self.other.contact_shape = None

    def _on_cars(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        victim, adversary = arbiter.shapes  # in the order of on_collision's types
        self.ego.touch(adversary)  # V's contact, as with a wall (ParkingSim._on_contact)
        self.other.touch(victim)
        self.other_hit_victim = True

    def _on_other_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self.other.touch(arbiter.shapes[1])
        self.other_hit_environment = True

    def tick(self, throttle: float, steer: float, brake: float, reverse: bool) -> bool:
        """One physics tick of both cars: V with this command, A with its held one; returns V's contact."""
        self.other.drive(*self._command)
        hit = super().tick(throttle, steer, brake, reverse)  # drives V and steps the space once
        self.other.settle()
        return hit


__all__ = ["OTHER_COLLISION_TYPE", "TwoCarSim"]
