import gymnasium as gym
import pytest

import toolkit.highway  # noqa: F401


@pytest.fixture
def make_highway():
    """Build highway envs that are closed after the test (libsumo allows one live simulation per process)."""
    envs = []

    def make(**kwargs):
        env = gym.make("toolkit/Highway-v0", **kwargs)
        envs.append(env)
        return env

    yield make
    for env in envs:
        env.close()


@pytest.fixture
def assert_plan_parks():
    """Check a Hybrid A* plan: every third pose's car footprint clears the env's walls and parked cars, and the
    follower, from the same start (at most 2 re-plans), parks without a collision."""
    import math

    import numpy as np

    from parking.geometry import polygons_overlap, rect_corners
    from parking.planning import plan_and_park

    def check(env, planner, plan, seed: int) -> None:
        u = env.unwrapped
        v = u.config.vehicle
        obstacles = np.concatenate([u.geometry.walls, u.npv_polygons])
        for x, y, yaw, _ in plan.poses[::3]:  # rear-axle poses -> car footprint
            cx, cy = x + v.rear_axle_to_cg_m * math.cos(yaw), y + v.rear_axle_to_cg_m * math.sin(yaw)
            assert not polygons_overlap(rect_corners(cx, cy, yaw, v.length_m, v.width_m), obstacles).any()
        env.reset(seed=seed)
        info = plan_and_park(env, planner, max_replans=2)
        assert info["success"] and not info["collision"], info["termination_reason"]

    return check
