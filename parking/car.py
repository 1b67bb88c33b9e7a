"""One car in a pymunk space: a dynamic box driven by the kinematic bicycle model of thesis Eq. (4.1).

The model (reference point = centre of gravity):

    x' = V cos(psi + beta),  y' = V sin(psi + beta),  V' = u1,  psi' = V / l_r * sin(beta),
    beta = atan(l_r / (l_f + l_r) * tan(delta)),

with the acceleration u1 from throttle / brake / reverse gear and rolling resistance. The car is a pymunk
*dynamic* body (a kinematic one gets no contact response and drives through walls, pymunk-facts.md): each
tick its velocity is set from the model (:meth:`Car.drive`), the space is stepped by its owner, and when a
contact happened the solver's resulting speed along the model's direction of travel is copied back into V
(:meth:`Car.settle`), so the car stops at an obstacle instead of sinking into it. Pose is always read back
from the body. The one-car and two-car simulators (``parking.sim``, ``parking.adversarial.sim``) hold their
cars as this class.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pymunk

from parking.geometry import rect_corners
from parking.vehicle import VehicleConfig

try:  # pymunk's cffi layer: the public property setters cost ~4 µs each through a typing mixin.
    from pymunk._chipmunk import lib as chipmunk

    FAST_PATH = all(hasattr(chipmunk, f) for f in ("cpBodySetVelocity", "cpBodySetAngularVelocity", "cpSpaceStep",
                                                   "cpBodyGetPosition", "cpBodyGetAngle", "cpBodyGetVelocity",
                                                   "cpBodyGetAngularVelocity"))
except ImportError:  # pragma: no cover - other pymunk builds
    chipmunk = None
    FAST_PATH = False

_G = 9.81  # gravity [m/s^2], for rolling resistance


class Car:
    """A car's pymunk body and shape, its model state (speed V, wheel angle) and what it last touched.

    Per physics tick the owner of the space calls :meth:`drive`, steps the space, then :meth:`settle`. The
    space's collision handlers report each contact with :meth:`touch`. ``fast`` reads and writes the body
    through Chipmunk directly (safe while no collision callback adds or removes objects during a step, which
    is what ``Space.step`` guards against).
    """

    def __init__(self, space: pymunk.Space, vehicle: VehicleConfig, dt: float, collision_type: int,
                 at: tuple[float, float, float], fast: bool = True) -> None:
        self.vehicle = vehicle
        self.dt = dt
        self.collision_type = collision_type
        self._space = space
        self.fast = bool(fast and FAST_PATH)
        # Constants of the hot loop.
        self._lr = vehicle.rear_axle_to_cg_m
        self._lr_over_l = vehicle.rear_axle_to_cg_m / vehicle.wheelbase_m
        self._max_steer = math.radians(vehicle.max_steer_deg)
        self._a_max = vehicle.max_accel_mps2
        self._b_max = vehicle.max_brake_mps2
        self._roll = vehicle.rolling_resistance * _G
        self._v_max = vehicle.max_speed_mps
        self._v_rev = vehicle.max_reverse_speed_mps
        self.body: pymunk.Body | None = None
        self.shape: pymunk.Shape | None = None
        self._cbody: object | None = None  # the Chipmunk body on the fast path
        self._travel = (0.0, 1.0, 0.0)  # this tick's model speed and direction of travel (cos, sin)
        self.place(*at)

    def place(self, x: float, y: float, yaw: float, speed: float = 0.0) -> None:
        """A fresh body at (x, y, yaw), moving at ``speed`` along its heading, with no contact remembered.

        Fresh, because Chipmunk keeps the position-correction velocity of the last contact in the body and
        applies it on the next step: a teleported old body would get a kick."""
        v = self.vehicle
        if self.body is not None:
            self._space.remove(self.shape, self.body)
        hl, hw = 0.5 * v.length_m, 0.5 * v.width_m
        body = pymunk.Body(v.mass_kg, pymunk.moment_for_box(v.mass_kg, (v.length_m, v.width_m)))
        body.position = (x, y)
        body.angle = yaw
        shape = pymunk.Poly(body, [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)])
        shape.collision_type = self.collision_type
        shape.friction = 0.0
        shape.elasticity = 0.0
        self._space.add(body, shape)
        self._space.step(0.0)  # runs pymunk's one-off checks of the new body; Chipmunk ignores a zero step
        self.body, self.shape = body, shape
        self._cbody = body._body if self.fast else None
        body.velocity = (speed * math.cos(yaw), speed * math.sin(yaw))
        self.speed = float(speed)  # V of Eq. (4.1), signed (negative = backwards) [m/s]
        self.steer = 0.0  # front wheel angle delta [rad]
        self.contact = False  # touched something during the last tick
        self.contact_shape: pymunk.Shape | None = None  # what it last touched

    def touch(self, shape: pymunk.Shape) -> None:
        """A contact with ``shape`` in this tick (called by the space's collision handlers)."""
        self.contact = True
        self.contact_shape = shape

    def next_speed(self, v: float, throttle: float, brake: float, reverse: bool) -> float:
        """V after one tick: drive force in the selected gear, then brake + rolling resistance towards rest."""
        dt = self.dt
        v += (-throttle if reverse else throttle) * self._a_max * dt
        decel = (brake * self._b_max + self._roll) * dt
        if v > decel:
            v -= decel
        elif v < -decel:
            v += decel
        else:
            v = 0.0
        return min(max(v, -self._v_rev), self._v_max)

    def drive(self, throttle: float, steer: float, brake: float, reverse: bool) -> None:
        """Set the body's velocity for the next step of the space from the model and this command.

        ``throttle``, ``brake`` in [0, 1]; ``steer`` in [-1, 1] (fraction of the max wheel angle); ``reverse``
        selects the gear the throttle pushes in.
        """
        dt = self.dt
        v = self.next_speed(self.speed, throttle, brake, reverse)
        delta = steer * self._max_steer
        self.steer = delta
        beta = math.atan(self._lr_over_l * math.tan(delta))
        w = v / self._lr * math.sin(beta)
        # Chipmunk moves the body along a straight line per tick (p += v dt, angle += w dt). Pointing that line
        # at the mid-tick heading makes it the chord of the model's circular arc: the path keeps the exact
        # turning radius instead of spiralling outwards like a plain Euler step (5 cm per 20 m at full lock).
        cb = self._cbody
        if cb is not None:
            heading = chipmunk.cpBodyGetAngle(cb) + beta + 0.5 * w * dt
            cx, cy = math.cos(heading), math.sin(heading)
            chipmunk.cpBodySetVelocity(cb, (v * cx, v * cy))
            chipmunk.cpBodySetAngularVelocity(cb, w)
        else:
            body = self.body
            heading = body.angle + beta + 0.5 * w * dt
            cx, cy = math.cos(heading), math.sin(heading)
            body.velocity = (v * cx, v * cy)
            body.angular_velocity = w
        self._travel = (v, cx, cy)
        self.contact = False

    def settle(self) -> None:
        """After the step: V is the model's, or where a contact changed the velocity, the solver's speed along
        the direction of travel."""
        v, cx, cy = self._travel
        if self.contact:
            vx, vy = self.velocity
            v = vx * cx + vy * cy
        self.speed = v

    def predict(self, throttle: float, steer: float, brake: float, reverse: bool, ticks: int) -> np.ndarray:
        """Poses (K, 3) the model reaches holding the command for ``ticks`` ticks, then braking fully to rest.

        The same equations as :meth:`drive` without the physics: what the car would do if nothing is in the way.
        """
        return self.predict_each(throttle, (steer,), brake, reverse, ticks)[0]

    def predict_each(self, throttle: float, steers: Sequence[float], brake: float, reverse: bool,
                     ticks: int) -> list[np.ndarray]:
        """:meth:`predict` for each of several steerings with the same pedals and gear (the brake assist's
        fallbacks): the speeds do not depend on the steering, so they are rolled out once."""
        speeds = []
        v = self.speed
        k = 0
        while k < ticks or v != 0.0:
            if k >= ticks:
                throttle, brake = 0.0, 1.0
            v = self.next_speed(v, throttle, brake, reverse)
            speeds.append(v)
            k += 1
        dt = self.dt
        x0, y0, yaw0 = self.pose
        out = []
        for steer in steers:
            beta = math.atan(self._lr_over_l * math.tan(steer * self._max_steer))
            turn = math.sin(beta) / self._lr
            x, y, yaw = x0, y0, yaw0
            poses = []
            for v in speeds:
                w = v * turn
                heading = yaw + beta + 0.5 * w * dt
                x += v * math.cos(heading) * dt
                y += v * math.sin(heading) * dt
                yaw += w * dt
                poses.append((x, y, yaw))
            out.append(np.array(poses, dtype=np.float64).reshape(-1, 3))
        return out

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the body's centre [m, m, rad]."""
        cb = self._cbody
        if cb is not None:
            p = chipmunk.cpBodyGetPosition(cb)
            return p.x, p.y, chipmunk.cpBodyGetAngle(cb)
        p = self.body.position
        return p.x, p.y, self.body.angle

    @property
    def velocity(self) -> tuple[float, float]:
        """World-frame velocity of the body's centre [m/s]."""
        cb = self._cbody
        v = chipmunk.cpBodyGetVelocity(cb) if cb is not None else self.body.velocity
        return v.x, v.y

    @property
    def yaw_rate(self) -> float:
        """Angular velocity of the body [rad/s]."""
        cb = self._cbody
        return chipmunk.cpBodyGetAngularVelocity(cb) if cb is not None else self.body.angular_velocity

    def corners(self) -> np.ndarray:
        """The car's footprint (4, 2) now."""
        x, y, yaw = self.pose
        return rect_corners(x, y, yaw, self.vehicle.length_m, self.vehicle.width_m)


__all__ = ["FAST_PATH", "Car", "chipmunk"]
