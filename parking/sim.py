"""pymunk rigid-body simulator of the ego car among walls and parked cars.

The ego moves by the kinematic bicycle model of thesis Eq. (4.1) (reference point = centre of gravity):

    x' = V cos(psi + beta),  y' = V sin(psi + beta),  V' = u1,  psi' = V / l_r * sin(beta),
    beta = atan(l_r / (l_f + l_r) * tan(delta)),

with the acceleration u1 from throttle / brake / reverse gear and rolling resistance. The car is a pymunk
*dynamic* body (a kinematic one gets no contact response and drives through walls, pymunk-facts.md): each
tick its velocity is set from the model, the space is stepped, and when a contact happened the solver's
resulting speed along the model's direction of travel is copied back into V, so the car stops at an
obstacle instead of sinking into it. Pose is always read back from the body.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pymunk

try:  # pymunk's cffi layer: the public property setters cost ~4 µs each through a typing mixin.
    from pymunk._chipmunk import lib as _cp

    _FAST = all(hasattr(_cp, f) for f in ("cpBodySetVelocity", "cpBodySetAngularVelocity", "cpSpaceStep",
                                          "cpBodyGetPosition", "cpBodyGetAngle", "cpBodyGetVelocity",
                                          "cpBodyGetAngularVelocity"))
except ImportError:  # pragma: no cover - other pymunk builds
    _cp = None
    _FAST = False

from parking.config import SimConfig, VehicleConfig

EGO_COLLISION_TYPE = 1
OBSTACLE_COLLISION_TYPE = 2
_G = 9.81  # gravity [m/s^2], for rolling resistance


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
        self._contact = False
        self._npv_key_of_shape: dict[pymunk.Shape, int] = {}
        self.contact_shape: pymunk.Shape | None = None  # the obstacle of the last contact
        # Fast path: call Chipmunk directly for the per-tick velocity set / step / pose read. Safe because the
        # only callback (pre_solve) never adds or removes objects, which is what Space.step guards against.
        self._fast = bool(fast and _FAST)
        self.body: pymunk.Body | None = None
        self._make_ego(-100.0, -100.0, 0.0)  # parked outside the walls until the first place_ego
        # Constants of the hot loop.
        self._lr = vehicle.rear_axle_to_cg_m
        self._lr_over_l = vehicle.rear_axle_to_cg_m / vehicle.wheelbase_m
        self._max_steer = math.radians(vehicle.max_steer_deg)
        self._a_max = vehicle.max_accel_mps2
        self._b_max = vehicle.max_brake_mps2
        self._roll = vehicle.rolling_resistance * _G
        self._v_max = vehicle.max_speed_mps
        self._v_rev = vehicle.max_reverse_speed_mps
        self.speed = 0.0  # V of Eq. (4.1), signed (negative = backwards) [m/s]
        self.steer = 0.0  # front wheel angle delta [rad]

    @staticmethod
    def _prep_obstacle(shape: pymunk.Shape) -> None:
        shape.collision_type = OBSTACLE_COLLISION_TYPE
        shape.friction = 0.0
        shape.elasticity = 0.0

    def _on_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self._contact = True
        self.contact_shape = arbiter.shapes[1]  # shapes come in the order of on_collision's types

    def contacted_npv(self) -> int | None:
        """Key of the parked car the last contact was with (see ``set_npvs``); None for a wall or no contact."""
        return self._npv_key_of_shape.get(self.contact_shape) if self.contact_shape is not None else None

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

    def _make_ego(self, x: float, y: float, yaw: float) -> None:
        """(Re)create the ego body. A fresh body carries no solver state: Chipmunk keeps the position-correction
        velocity of the last contact in the body and applies it on the next step, so a teleported old body
        would get a kick."""
        v = self.vehicle
        if self.body is not None:
            self._space.remove(self._ego_shape, self.body)
        hl, hw = 0.5 * v.length_m, 0.5 * v.width_m
        body = pymunk.Body(v.mass_kg, pymunk.moment_for_box(v.mass_kg, (v.length_m, v.width_m)))
        body.position = (x, y)
        body.angle = yaw
        shape = pymunk.Poly(body, [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)])
        shape.collision_type = EGO_COLLISION_TYPE
        shape.friction = 0.0
        shape.elasticity = 0.0
        self._space.add(body, shape)
        self._space.step(0.0)  # runs pymunk's one-off checks of the new body; Chipmunk ignores a zero step
        self.body, self._ego_shape = body, shape
        if self._fast:
            self._cbody = body._body
            self._cspace = self._space._space

    def place_ego(self, x: float, y: float, yaw: float, speed: float = 0.0) -> None:
        """Put a fresh ego at (x, y, yaw), moving at ``speed`` along its heading (default: at rest)."""
        self._make_ego(x, y, yaw)
        self.body.velocity = (speed * math.cos(yaw), speed * math.sin(yaw))
        self.speed = float(speed)
        self.steer = 0.0
        self._contact = False
        self.contact_shape = None

    def _next_speed(self, v: float, throttle: float, brake: float, reverse: bool) -> float:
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

    def predict(self, throttle: float, steer: float, brake: float, reverse: bool, ticks: int) -> np.ndarray:
        """Poses (K, 3) the model reaches holding the command for ``ticks`` ticks, then braking fully to rest.

        The same equations as :meth:`tick` without the physics: what the ego would do if nothing is in the way.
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
            v = self._next_speed(v, throttle, brake, reverse)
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

    def tick(self, throttle: float, steer: float, brake: float, reverse: bool) -> bool:
        """Advance one physics tick; returns whether the ego touched a wall or NPV during it.

        ``throttle``, ``brake`` in [0, 1]; ``steer`` in [-1, 1] (fraction of the max wheel angle);
        ``reverse`` selects the gear the throttle pushes in.
        """
        dt = self.dt
        v = self._next_speed(self.speed, throttle, brake, reverse)
        delta = steer * self._max_steer
        self.steer = delta
        beta = math.atan(self._lr_over_l * math.tan(delta))
        w = v / self._lr * math.sin(beta)
        # Chipmunk moves the body along a straight line per tick (p += v dt, angle += w dt). Pointing that line
        # at the mid-tick heading makes it the chord of the model's circular arc: the path keeps the exact
        # turning radius instead of spiralling outwards like a plain Euler step (5 cm per 20 m at full lock).
        self._contact = False
        if self._fast:
            cb = self._cbody
            heading = _cp.cpBodyGetAngle(cb) + beta + 0.5 * w * dt  # mid-tick heading, see below
            cx, cy = math.cos(heading), math.sin(heading)
            _cp.cpBodySetVelocity(cb, (v * cx, v * cy))
            _cp.cpBodySetAngularVelocity(cb, w)
            _cp.cpSpaceStep(self._cspace, dt)
            if self._contact:
                bv = _cp.cpBodyGetVelocity(cb)
                v = bv.x * cx + bv.y * cy
        else:
            body = self.body
            heading = body.angle + beta + 0.5 * w * dt
            cx, cy = math.cos(heading), math.sin(heading)
            body.velocity = (v * cx, v * cy)
            body.angular_velocity = w
            self._space.step(dt)
            if self._contact:
                # The solver changed the velocity: carry its speed along the direction of travel into V.
                bv = body.velocity
                v = bv.x * cx + bv.y * cy
        self.speed = v
        return self._contact

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the body's centre [m, m, rad]."""
        return body_pose(self.body, self._cbody if self._fast else None)

    @property
    def velocity(self) -> tuple[float, float]:
        """World-frame velocity of the body's centre [m/s]."""
        return body_velocity(self.body, self._cbody if self._fast else None)

    @property
    def yaw_rate(self) -> float:
        """Angular velocity of the body [rad/s]."""
        return body_yaw_rate(self.body, self._cbody if self._fast else None)

    def query_overlaps(self) -> bool:
        """Whether the ego shape currently overlaps any obstacle (pymunk shape query)."""
        return any(hit.shape is not None and hit.shape.collision_type == OBSTACLE_COLLISION_TYPE
                   for hit in self._space.shape_query(self._ego_shape))


def body_pose(body: pymunk.Body, cbody: object | None) -> tuple[float, float, float]:
    """A body's (x, y, yaw) [m, m, rad]; through the C body ``cbody`` where given (pymunk's Python layer costs
    more than the read)."""
    if cbody is not None:
        p = _cp.cpBodyGetPosition(cbody)
        return p.x, p.y, _cp.cpBodyGetAngle(cbody)
    p = body.position
    return p.x, p.y, body.angle


def body_velocity(body: pymunk.Body, cbody: object | None) -> tuple[float, float]:
    """A body's world-frame velocity [m/s] (``cbody`` as for :func:`body_pose`)."""
    if cbody is not None:
        v = _cp.cpBodyGetVelocity(cbody)
        return v.x, v.y
    v = body.velocity
    return v.x, v.y


def body_yaw_rate(body: pymunk.Body, cbody: object | None) -> float:
    """A body's angular velocity [rad/s] (``cbody`` as for :func:`body_pose`)."""
    return _cp.cpBodyGetAngularVelocity(cbody) if cbody is not None else body.angular_velocity
