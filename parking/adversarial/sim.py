"""The pymunk simulator with a second car: the adversary A beside the ego V, in one space (§5.2).

:class:`TwoCarSim` is a :class:`~parking.sim.ParkingSim` whose every tick also drives A: A's velocity is set
from the same kinematic bicycle model (Eq. 4.1, V's vehicle and limits) with its held command, the ego's
``tick`` sets V's and steps the space once, and A, like V, takes the solver's speed back after a contact. Both
cars are dynamic bodies, so they push each other and stop at walls and parked cars.

Contacts: V touching A counts as V's contact (``ParkingSim.tick`` returns True, ``contact_shape`` is A's);
A's own contacts are flagged per decision (``begin_decision`` clears them): with a wall or parked car
(``other_hit_environment``, its shape in ``other_contact_shape``) and with V (``other_hit_victim``).

``ParkingEnv.reset`` draws the parked cars, installs them (``set_npvs``), places the ego and then scans its
first lidar frame; ``on_place_ego`` (a callable, set by the scene) runs right after the ego is placed, so A
is spawned where V's first frame already sees it.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pymunk

from parking.config import SimConfig, VehicleConfig
from parking.geometry import rect_corners
from parking.sim import (
    EGO_COLLISION_TYPE,
    OBSTACLE_COLLISION_TYPE,
    ParkingSim,
    _cp,
    body_pose,
    body_velocity,
    body_yaw_rate,
)

OTHER_COLLISION_TYPE = 3
_AWAY = (-200.0, -200.0)  # where A waits outside the walls between episodes (the ego waits at -100, -100)


class TwoCarSim(ParkingSim):
    """V (the ego, driven by ``tick``) and A (driven by ``set_other_command``) in one pymunk space."""

    def __init__(self, vehicle: VehicleConfig, sim: SimConfig, walls: np.ndarray, fast: bool = True) -> None:
        super().__init__(vehicle, sim, walls, fast)
        self._space.on_collision(EGO_COLLISION_TYPE, OTHER_COLLISION_TYPE, pre_solve=self._on_cars)
        self._space.on_collision(OTHER_COLLISION_TYPE, OBSTACLE_COLLISION_TYPE, pre_solve=self._on_other_contact)
        self.other_body: pymunk.Body | None = None
        self._make_other(*_AWAY, 0.0)
        self.other_speed = 0.0  # A's V of Eq. (4.1), signed [m/s]
        self.other_steer = 0.0  # A's front wheel angle [rad]
        self._command = (0.0, 0.0, 0.0, False)  # A's throttle, steer, brake, reverse
        self._other_tick_contact = False
        self.other_hit_environment = False
        self.other_hit_victim = False
        self.other_contact_shape: pymunk.Shape | None = None
        self.on_place_ego: Callable[[], None] | None = None

    # --- A's body -------------------------------------------------------------------------------------
    def _make_other(self, x: float, y: float, yaw: float) -> None:
        """(Re)create A's body, fresh as ``ParkingSim._make_ego`` makes the ego's (no solver state carried over)."""
        v = self.vehicle
        if self.other_body is not None:
            self._space.remove(self.other_shape, self.other_body)
        hl, hw = 0.5 * v.length_m, 0.5 * v.width_m
        body = pymunk.Body(v.mass_kg, pymunk.moment_for_box(v.mass_kg, (v.length_m, v.width_m)))
        body.position = (x, y)
        body.angle = yaw
        shape = pymunk.Poly(body, [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)])
        shape.collision_type = OTHER_COLLISION_TYPE
        shape.friction = 0.0
        shape.elasticity = 0.0
        self._space.add(body, shape)
        self._space.step(0.0)
        self.other_body, self.other_shape = body, shape
        if self._fast:
            self._other_cbody = body._body

    def place_ego(self, x: float, y: float, yaw: float, speed: float = 0.0) -> None:
        """The ego as ``ParkingSim.place_ego`` (A moved out of the lot first), then ``on_place_ego``."""
        self._make_other(*_AWAY, 0.0)
        super().place_ego(x, y, yaw, speed)
        if self.on_place_ego is not None:
            self.on_place_ego()

    def place_other(self, x: float, y: float, yaw: float, speed: float = 0.0) -> None:
        """Put a fresh A at (x, y, yaw), moving at ``speed`` along its heading, its command released."""
        self._make_other(x, y, yaw)
        self.other_body.velocity = (speed * math.cos(yaw), speed * math.sin(yaw))
        self.other_speed = float(speed)
        self.other_steer = 0.0
        self._command = (0.0, 0.0, 0.0, False)
        self.begin_decision()

    def set_other_command(self, throttle: float, steer: float, brake: float, reverse: bool) -> None:
        """A's command for the next ticks (``throttle``, ``brake`` in [0, 1], ``steer`` in [-1, 1])."""
        self._command = (float(throttle), float(steer), float(brake), bool(reverse))

    def begin_decision(self) -> None:
        """Clear A's contact flags: they then say what A touched during the decision that follows."""
        self.other_hit_environment = False
        self.other_hit_victim = False
        self.other_contact_shape = None

    def other_contacted_npv(self) -> int | None:
        """Key of the parked car A's last contact was with (as ``contacted_npv``); None for a wall or none."""
        shape = self.other_contact_shape
        return self._npv_key_of_shape.get(shape) if shape is not None else None

    def other_corners(self) -> np.ndarray:
        """A's footprint (4, 2)."""
        x, y, yaw = self.other_pose
        return rect_corners(x, y, yaw, self.vehicle.length_m, self.vehicle.width_m)

    # --- stepping -------------------------------------------------------------------------------------
    def _on_cars(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self._contact = True  # V's contact, as with a wall (ParkingSim._on_contact)
        self.contact_shape = arbiter.shapes[1]
        self._other_tick_contact = True
        self.other_hit_victim = True

    def _on_other_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self._other_tick_contact = True
        self.other_hit_environment = True
        self.other_contact_shape = arbiter.shapes[1]

    def tick(self, throttle: float, steer: float, brake: float, reverse: bool) -> bool:
        """One physics tick of both cars: V with this command, A with its held one; returns V's contact."""
        a_throttle, a_steer, a_brake, a_reverse = self._command
        dt = self.dt
        # A's velocity: the model of ParkingSim.tick (the chord of the tick's arc), before the shared step.
        v = self._next_speed(self.other_speed, a_throttle, a_brake, a_reverse)
        delta = a_steer * self._max_steer
        self.other_steer = delta
        beta = math.atan(self._lr_over_l * math.tan(delta))
        w = v / self._lr * math.sin(beta)
        if self._fast:
            cb = self._other_cbody
            heading = _cp.cpBodyGetAngle(cb) + beta + 0.5 * w * dt
            cx, cy = math.cos(heading), math.sin(heading)
            _cp.cpBodySetVelocity(cb, (v * cx, v * cy))
            _cp.cpBodySetAngularVelocity(cb, w)
        else:
            body = self.other_body
            heading = body.angle + beta + 0.5 * w * dt
            cx, cy = math.cos(heading), math.sin(heading)
            body.velocity = (v * cx, v * cy)
            body.angular_velocity = w
        self._other_tick_contact = False
        hit = super().tick(throttle, steer, brake, reverse)  # sets V's velocity and steps the space once
        if self._other_tick_contact:  # the solver changed A's velocity: its speed along the travel into V
            bv = self.other_velocity
            v = bv[0] * cx + bv[1] * cy
        self.other_speed = v
        return hit

    # --- A's state ------------------------------------------------------------------------------------
    @property
    def other_pose(self) -> tuple[float, float, float]:
        """A's (x, y, yaw) [m, m, rad]."""
        return body_pose(self.other_body, self._other_cbody if self._fast else None)

    @property
    def other_velocity(self) -> tuple[float, float]:
        """A's world-frame velocity [m/s]."""
        return body_velocity(self.other_body, self._other_cbody if self._fast else None)

    @property
    def other_yaw_rate(self) -> float:
        """A's angular velocity [rad/s]."""
        return body_yaw_rate(self.other_body, self._other_cbody if self._fast else None)


__all__ = ["OTHER_COLLISION_TYPE", "TwoCarSim"]
