"""Hybrid A* baseline: Reeds-Shepp shots reach their goal, plans are collision-free, the env is parked."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import parking
from parking.planning import HybridAStarConfig, HybridAStarPlanner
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
def test_plan_is_collision_free_and_parks_the_car(layout: str, seed: int, assert_plan_parks) -> None:
    env = gym.make(parking.ENV_IDS[layout])
    env.reset(seed=seed)
    planner = HybridAStarPlanner(HybridAStarConfig(time_limit_s=math.inf))  # bounded by expansions: no flakes
    plan = planner.plan(env)
    assert plan.found and plan.plan_time_s < 10.0
    assert_plan_parks(env, planner, plan, seed)
