"""Hybrid A* baseline: Reeds-Shepp shots reach their goal, plans are collision-free, the env is parked."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import parking
from parking.geometry import polygons_overlap, rect_corners
from parking.planning import HybridAStarConfig, HybridAStarPlanner, plan_and_park
from parking.planning.reeds_shepp import integrate, shortest_paths


def test_reeds_shepp_paths_end_exactly_at_the_goal() -> None:
    rng = np.random.default_rng(0)
    found = 0
    for _ in range(200):
        start = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi))
        goal = (rng.uniform(-15, 15), rng.uniform(-15, 15), rng.uniform(-math.pi, math.pi))
        paths = shortest_paths(start, goal, 5.07)
        found += bool(paths)
        for p in paths[:2]:
            end = integrate(start, p, 5.07, 0.1)[-1]
            assert math.hypot(end[0] - goal[0], end[1] - goal[1]) < 1e-6
            assert abs((end[2] - goal[2] + math.pi) % (2 * math.pi) - math.pi) < 1e-6
        assert [p.length for p in paths] == sorted(p.length for p in paths)
    assert found == 200  # all five word families connect every pair


@pytest.mark.parametrize("layout,seed", [("perpendicular", 3), ("skewed", 0), ("parallel", 0)])
def test_plan_is_collision_free_and_parks_the_car(layout: str, seed: int) -> None:
    env = gym.make(parking.ENV_IDS[layout])
    env.reset(seed=seed)
    u = env.unwrapped
    planner = HybridAStarPlanner(HybridAStarConfig(time_limit_s=math.inf))  # bounded by expansions: no flakes
    plan = planner.plan(env)
    assert plan.found and plan.plan_time_s < 10.0
    v = u.config.vehicle
    obstacles = np.concatenate([u.geometry.walls, u.npv_polygons])
    for x, y, yaw, _ in plan.poses[::3]:  # rear-axle poses -> car footprint
        cx, cy = x + v.rear_axle_to_cg_m * math.cos(yaw), y + v.rear_axle_to_cg_m * math.sin(yaw)
        assert not polygons_overlap(rect_corners(cx, cy, yaw, v.length_m, v.width_m), obstacles).any()
    env.reset(seed=seed)
    info = plan_and_park(env, planner, max_replans=2)
    assert info["success"] and not info["collision"], info["termination_reason"]
