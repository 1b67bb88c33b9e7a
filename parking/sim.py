"""pymunk rigid-body simulator of the ego car among walls and parked cars.

The ego is a :class:`~parking.car.Car` (the kinematic bicycle model of thesis Eq. (4.1) driving a dynamic
pymunk body); this module holds the space it drives in: the static walls and parked cars, the contact handler
and the stepping at ``SimConfig.physics_hz``. The ego's pose, speed, velocity, yaw rate and predictions are
offered here as well, the single-car API of the envs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pymunk

from parking.car import Car, chipmunk
from parking.config import SimConfig, VehicleConfig

EGO_COLLISION_TYPE = 1
OBSTACLE_COLLISION_TYPE = 2
_PARKED_AT = (-100.0, -100.0, 0.0)  # where the ego waits outside the walls until the first place_ego


class ParkingSim:
    """One ego car in a static world; stepping at ``SimConfig.physics_hz``."""

    def __init__(self, vehicle: VehicleConfig, sim: SimConfig, walls: np.ndarray, fast: bool = True) -> None:
        self.vehicle = vehicle
        self.dt = sim.dt
        self._space = pymunk.Space()
        self._space.collision_slop = sim.collision_slop_m  # metres, not pixels (pymunk-facts.md)
        self._space.iterations = 10
        for poly in walls:
            shape = pymunk.Poly(self._space.static_body, [tuple(p) for p in poly])
            self._prep_obstacle(shape)
            self._space.add(shape)
        self._npv: list[tuple[pymunk.Body, pymunk.Shape]] = []
        self._npv_pool: dict[int, tuple[pymunk.Body, pymunk.Shape]] = {}
        self._space.on_collision(EGO_COLLISION_TYPE, OBSTACLE_COLLISION_TYPE, pre_solve=self._on_contact)
        self._npv_key_of_shape: dict[pymunk.Shape, int] = {}
        self.ego = Car(self._space, vehicle, self.dt, EGO_COLLISION_TYPE, _PARKED_AT, fast)
        # Fast path (Car): step the space through Chipmunk directly, as the cars set and read their bodies.
        self._cspace = self._space._space if self.ego.fast else None

    @staticmethod
    def _prep_obstacle(shape: pymunk.Shape) -> None:
        shape.collision_type = OBSTACLE_COLLISION_TYPE
        shape.friction = 0.0
        shape.elasticity = 0.0

    def _on_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self.ego.touch(arbiter.shapes[1])  # shapes come in the order of on_collision's types

    def contacted_npv(self, car: Car | None = None) -> int | None:
        """Key of the parked car the last contact of ``car`` (default: the ego) was with (see ``set_npvs``); None
        for a wall, another car or no contact."""
        shape = (car or self.ego).contact_shape
        return self._npv_key_of_shape.get(shape) if shape is not None else None

    def set_npvs(self, polygons: np.ndarray, keys: tuple[int, ...] | None = None) -> None:
        """Replace the parked cars by static boxes with the given corners (N, 4, 2).

        With ``keys`` (e.g. slot indices; same key = same polygon) the boxes are built once and reused, which
        makes a reset ~3x cheaper than constructing new pymunk bodies every episode.
        """
        for body, shape in self._npv:
            self._space.remove(shape, body)
        self._npv = []
        self._npv_key_of_shape = {}
        for i, poly in enumerate(polygons):
            key = None if keys is None else keys[i]
            pair = self._npv_pool.get(key) if key is not None else None
            if pair is None:
                body = pymunk.Body(body_type=pymunk.Body.STATIC)
                shape = pymunk.Poly(body, [tuple(p) for p in poly])
                self._prep_obstacle(shape)
                pair = (body, shape)
                if key is not None:
                    self._npv_pool[key] = pair
            self._space.add(*pair)
            self._npv.append(pair)
            self._npv_key_of_shape[pair[1]] = i if key is None else key

    def place_ego(self, x: float, y: float, yaw: float, speed: float = 0.0) -> None:
        """Put a fresh ego at (x, y, yaw), moving at ``speed`` along its heading (default: at rest)."""
        self.ego.place(x, y, yaw, speed)

    def tick(self, throttle: float, steer: float, brake: float, reverse: bool) -> bool:
        """Advance one physics tick; returns whether the ego touched a wall or NPV during it.

        ``throttle``, ``brake`` in [0, 1]; ``steer`` in [-1, 1] (fraction of the max wheel angle);
        ``reverse`` selects the gear the throttle pushes in.
        """
        self.ego.drive(throttle, steer, brake, reverse)
        self._step()
        self.ego.settle()
        return self.ego.contact

    def _step(self) -> None:
        """One physics tick of the space (the bodies' velocities already set by their cars)."""
        if self._cspace is not None:
            chipmunk.cpSpaceStep(self._cspace, self.dt)
        else:
            self._space.step(self.dt)

    def predict(self, throttle: float, steer: float, brake: float, reverse: bool, ticks: int) -> np.ndarray:
        """The ego's :meth:`Car.predict`."""
        return self.ego.predict(throttle, steer, brake, reverse, ticks)

    def predict_each(self, throttle: float, steers: Sequence[float], brake: float, reverse: bool,
                     ticks: int) -> list[np.ndarray]:
        """The ego's :meth:`Car.predict_each`."""
        return self.ego.predict_each(throttle, steers, brake, reverse, ticks)

    @property
    def speed(self) -> float:
        """The ego's V of Eq. (4.1), signed (negative = backwards) [m/s]; settable."""
        return self.ego.speed

    @speed.setter
    def speed(self, value: float) -> None:
        self.ego.speed = value

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the ego's centre [m, m, rad]."""
        return self.ego.pose

    @property
    def velocity(self) -> tuple[float, float]:
        """World-frame velocity of the ego's centre [m/s]."""
        return self.ego.velocity

    @property
    def yaw_rate(self) -> float:
        """Angular velocity of the ego [rad/s]."""
        return self.ego.yaw_rate

    def query_overlaps(self) -> bool:
        """Whether the ego shape currently overlaps any obstacle (pymunk shape query)."""
        return any(hit.shape is not None and hit.shape.collision_type == OBSTACLE_COLLISION_TYPE
                   for hit in self._space.shape_query(self.ego.shape))
