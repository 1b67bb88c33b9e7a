"""Hybrid A* on §4.1's scenes (issue 35): the one planner plans collision-free in the garage and the obstacle field,
its follower parks there on the learned agent's evaluation seeds, its goals lie where the env counts success, and
an enclosed target in the 80 x 80 m field ends with a no-path reason within the planner's bounds."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import parking
from parking.layouts import ego_in_slot
from parking.planning import HybridAStarConfig, HybridAStarPlanner, Scene

EVAL_SEED = 1_000_000  # toolkit.experiments.options.EVAL_BASE_SEED: the learned agent's first test episode
NO_PATH = {"unreachable", "goal_blocked", "start_blocked", "exhausted", "expansion_limit", "time_limit"}


def _env(scene: str, level: int | None) -> gym.Env:
    return gym.make(parking.env_id_of(scene), **({"level": level} if level is not None else {}))


def _planner(env: gym.Env, **cfg: float) -> HybridAStarPlanner:
    # bounded by expansions, not the wall clock: no flakes on a loaded machine
    return HybridAStarPlanner(HybridAStarConfig(time_limit_s=math.inf, **cfg), vehicle=env.unwrapped.config.vehicle)


# Pinned: evaluation episodes that park (the first of the garage and of level 6; level 3's second).
@pytest.mark.parametrize("scene,level,seed", [("garage", None, EVAL_SEED), ("obstacles", 6, EVAL_SEED),
                                              ("obstacles", 3, EVAL_SEED + 1)])
def test_plan_is_collision_free_and_the_follower_parks(scene: str, level: int | None, seed: int,
                                                        assert_plan_parks) -> None:
    env = _env(scene, level)
    env.reset(seed=seed)
    planner = _planner(env)
    plan = planner.plan(env)
    assert plan.found, plan.reason
    assert len(env.unwrapped.npv_polygons) == (9 if scene == "garage" else level)  # closed lots' doors, or boxes
    assert_plan_parks(env, planner, plan, seed)


@pytest.mark.parametrize("scene,level", [("garage", None), ("obstacles", 6)])
def test_every_goal_pose_is_a_success_pose_of_the_env(scene: str, level: int | None) -> None:
    env = _env(scene, level)
    u = env.unwrapped
    planner = HybridAStarPlanner(vehicle=u.config.vehicle)
    v = u.config.vehicle
    for seed in range(EVAL_SEED, EVAL_SEED + 5):
        env.reset(seed=seed)
        goals = planner.scene(env).goals
        assert goals
        for x, y, yaw in goals:
            cx, cy = x + v.rear_axle_to_cg_m * math.cos(yaw), y + v.rear_axle_to_cg_m * math.sin(yaw)
            if scene == "garage":
                assert ego_in_slot(cx, cy, yaw, u.target, v, 0.0)
            else:
                assert math.hypot(cx - u.target.cx, cy - u.target.cy) <= u.config.obstacles.target_radius_m
        if scene == "obstacles":  # any heading counts: goals all round the circle
            assert len({round(g[2], 6) for g in goals}) == HybridAStarConfig().any_heading_goals


def _ring(cx: float, cy: float, half: float, gap: float = 0.0) -> list[np.ndarray]:
    """Four 0.3 m walls around (cx, cy); ``gap`` > 0 leaves an opening that wide in the east wall."""
    t = 0.3

    def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
        return np.array([(x0, y1), (x0, y0), (x1, y0), (x1, y1)], dtype=float)

    x0, x1, y0, y1 = cx - half, cx + half, cy - half, cy + half
    east = [box(x1, y0, x1 + t, y1)] if gap <= 0 else [box(x1, y0, x1 + t, cy - 0.5 * gap),
                                                        box(x1, cy + 0.5 * gap, x1 + t, y1)]
    return [box(x0 - t, y0 - t, x1 + t, y0), box(x0 - t, y1, x1 + t, y1 + t), box(x0 - t, y0, x0, y1), *east]


def test_an_enclosed_target_in_the_obstacle_field_has_no_path_within_the_bounds() -> None:
    env = _env("obstacles", 6)
    env.reset(seed=EVAL_SEED)
    u = env.unwrapped
    tx, ty = u.target.cx, u.target.cy
    # Walled in: the holonomic grid already cuts the start off.
    planner = HybridAStarPlanner(HybridAStarConfig(time_limit_s=5.0), vehicle=u.config.vehicle)
    sc = planner.scene(env)
    walled = Scene(sc.width_m, sc.height_m, np.concatenate([sc.obstacles, np.array(_ring(tx, ty, 3.5))]), sc.start,
                   sc.goals)
    plan = planner.plan_scene(walled)
    assert not plan.found and plan.reason == "unreachable" and plan.plan_time_s < 5.0
    # A 2.2 m door: a car's width gets in (so the grid does not cut it off), no car turns into the 7 m box: the
    # search runs to its bound and says which.
    bounded = HybridAStarPlanner(HybridAStarConfig(time_limit_s=2.0), vehicle=u.config.vehicle)
    door = Scene(sc.width_m, sc.height_m, np.concatenate([sc.obstacles, np.array(_ring(tx, ty, 3.5, gap=2.2))]),
                 sc.start, sc.goals)
    plan = bounded.plan_scene(door)
    assert not plan.found and plan.reason in NO_PATH and plan.plan_time_s < 2.0 + 1.0, plan.reason


def test_a_planner_of_another_car_is_refused() -> None:
    env = _env("garage", None)
    env.reset(seed=EVAL_SEED)
    with pytest.raises(ValueError, match="the planner's car is not the env's"):
        HybridAStarPlanner().plan(env)  # the lots' 1.93 m e-tron, not §4.1's 1.90 m collider
