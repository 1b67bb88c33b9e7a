"""Simulator: the pymunk body follows the kinematic bicycle model (Eq. 4.1); fast and public paths agree."""

from __future__ import annotations

import math

import numpy as np
import pytest

from parking.car import Car
from parking.config import SimConfig, VehicleConfig
from parking.layouts import build_geometry
from parking.sim import ParkingSim


def _sim(fast: bool = True) -> ParkingSim:
    return ParkingSim(VehicleConfig(), SimConfig(), build_geometry("perpendicular").walls, fast=fast)


def test_full_lock_circle_has_the_bicycle_model_radius() -> None:
    v = VehicleConfig()
    sim = _sim()
    sim.place_ego(25.0, 25.0, 0.0, speed=2.0)
    beta = math.atan(v.rear_axle_to_cg_m / v.wheelbase_m * math.tan(math.radians(v.max_steer_deg)))
    radius = v.rear_axle_to_cg_m / math.sin(beta)  # CG turning radius of Eq. (4.1)
    pts = []
    for _ in range(200):
        sim.tick(0.0, 1.0, 0.0, False)
        sim.speed = 2.0  # hold the speed: isolate the lateral kinematics
        pts.append(sim.pose[:2])
    pts = np.array(pts)
    # Fit a circle through the CG path: all points at the same distance from the centre.
    cx, cy = 25.0 - radius * math.sin(beta), 25.0 + radius * math.cos(beta)  # centre left of the CG velocity
    r = np.hypot(pts[:, 0] - cx, pts[:, 1] - cy)
    assert r == pytest.approx(np.full_like(r, radius), abs=1e-3)  # 1 mm after 20 m at full lock
    assert 5.0 < radius < 6.5  # e-tron-like turning circle (~11.5 m diameter)


def test_longitudinal_dynamics_caps_and_braking() -> None:
    v = VehicleConfig()
    sim = _sim()
    sim.place_ego(5.0, 12.5, 0.0)
    for _ in range(40):  # 1.2 s to top speed, ~16 m: stays clear of the east wall
        sim.tick(1.0, 0.0, 0.0, False)
    assert sim.speed == pytest.approx(v.max_speed_mps)  # capped (no-tunnelling bound)
    ticks = 0
    while sim.speed > 0:
        sim.tick(0.0, 0.0, 1.0, False)
        ticks += 1
    # 5 m/s at 8 + 0.15 m/s^2 -> 0.61 s = 13 ticks at 20 Hz; never rolls backwards under the brake.
    assert ticks == math.ceil(v.max_speed_mps / (v.max_brake_mps2 + 9.81 * v.rolling_resistance) / 0.05)
    for _ in range(5):
        sim.tick(0.0, 0.0, 1.0, True)
    assert sim.speed == 0.0
    for _ in range(40):
        sim.tick(1.0, 0.0, 0.0, True)
    assert sim.speed == pytest.approx(-v.max_reverse_speed_mps)


def test_fast_path_equals_public_pymunk_api() -> None:
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (300, 4))
    poses = []
    for fast in (True, False):
        sim = _sim(fast)
        sim.place_ego(10.0, 12.5, 0.3)
        out = []
        for a in actions:  # includes wall contacts: starts 10 m from the west wall
            sim.tick(max(a[0], 0.0), a[1], max(a[2], 0.0) * 0.2, a[3] > 0.5)
            out.append((*sim.pose, sim.speed))
        poses.append(np.array(out))
    assert np.array_equal(poses[0], poses[1])


def test_predict_each_gives_predicts_poses_for_each_steering_bit_for_bit() -> None:
    """The brake assist's fallbacks share one speed rollout; each steering's poses stay what predict gives."""
    sim = ParkingSim(VehicleConfig(), SimConfig(), build_geometry("perpendicular").walls)
    sim.place_ego(10.0, 12.0, 0.3, speed=1.2)
    steers = (-1.0, -0.5, 0.0, 0.5, 1.0)
    for throttle, brake, reverse, ticks in ((1.0, 0.0, False, 4), (0.3, 0.2, True, 4), (0.0, 1.0, False, 0)):
        each = sim.predict_each(throttle, steers, brake, reverse, ticks)
        for steer, poses in zip(steers, each, strict=True):
            assert np.array_equal(poses, sim.predict(throttle, steer, brake, reverse, ticks))
        assert len({len(p) for p in each}) == 1 and len(each[0]) >= ticks  # then braked to rest
    assert not np.array_equal(each[0], each[-1])  # the steerings drive apart


def test_the_ego_is_a_car_that_stops_at_a_wall_and_records_it_as_its_contact() -> None:
    v = VehicleConfig()
    sim = _sim()
    assert isinstance(sim.ego, Car)
    sim.place_ego(3.5, 12.5, math.pi)  # facing the west wall (x = 0) with 3.5 - 2.45 = 1.05 m to spare
    assert sim.ego.contact_shape is None
    hits = [sim.tick(1.0, 0.0, 0.0, False) for _ in range(40)]
    assert any(hits) and sim.ego.contact_shape is not None
    assert sim.contacted_npv() is None  # a wall, not a parked car
    assert sim.pose[0] == pytest.approx(0.5 * v.length_m, abs=0.05) and abs(sim.speed) < 0.5  # stopped at it
    sim.place_ego(10.0, 12.5, 0.0)
    assert sim.ego.contact_shape is None and not sim.ego.contact  # a fresh car remembers no contact
