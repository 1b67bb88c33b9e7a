"""Hybrid A* on random small maps: an enclosed or unreachable goal gives a clear no-path result within the
planner's bounds, never a hang or a crash; a found path keeps the safety margin."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from parking.planning import HybridAStarConfig, HybridAStarPlanner, Scene
from parking.planning.hybrid_astar import FlatField, clearance_field

W = H = 30.0  # a small lot: each plan costs milliseconds
# A smaller Reeds-Shepp table than the default (±16 m): start and goal are < 20 m apart, and it builds in ~0.5 s.
CFG = HybridAStarConfig(rs_table_half_width_m=8.0, max_expansions=400, time_limit_s=math.inf)
NO_PATH = {"unreachable", "goal_blocked", "start_blocked", "exhausted", "expansion_limit"}


def _box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([(x0, y1), (x0, y0), (x1, y0), (x1, y1)], dtype=float)


def _walls() -> list[np.ndarray]:
    t = 0.5
    return [_box(-t, -t, W + t, 0), _box(-t, H, W + t, H + t), _box(-t, 0, 0, H), _box(W, 0, W + t, H)]


def _ring(cx: float, cy: float, half: float, gap: float = 0.0) -> list[np.ndarray]:
    """Four 0.3 m walls around (cx, cy); ``gap`` > 0 leaves an opening that wide in the east wall."""
    t = 0.3
    x0, x1 = cx + half, cx + half + t
    east = [_box(x0, cy - half, x1, cy + half)] if gap <= 0 else [
        _box(x0, cy - half, x1, cy - 0.5 * gap), _box(x0, cy + 0.5 * gap, x1, cy + half)]
    return [_box(cx - half - t, cy - half - t, cx + half + t, cy - half), _box(cx - half - t, cy + half, cx + half + t,
            cy + half + t), _box(cx - half - t, cy - half, cx - half, cy + half), *east]


def _random_boxes(rng: np.random.Generator, n: int, keep_clear: list[tuple[float, float]]) -> list[np.ndarray]:
    out = []
    while len(out) < n:
        x, y = rng.uniform(1, W - 4, 2)
        w, h = rng.uniform(0.5, 3.0, 2)
        if all(math.hypot(x + w / 2 - px, y + h / 2 - py) > 6.5 for px, py in keep_clear):
            out.append(_box(x, y, x + w, y + h))
    return out


@pytest.fixture(scope="module")
def planner() -> HybridAStarPlanner:
    p = HybridAStarPlanner(CFG)
    p.rs_table()  # built once for the module, not counted in any plan
    return p


def test_an_enclosed_goal_is_refused_at_once(planner: HybridAStarPlanner) -> None:
    rng = np.random.default_rng(0)
    for _ in range(40):
        gx, gy = rng.uniform(12, 20, 2)
        start = (rng.uniform(4.5, 5.5), rng.uniform(5.0, 25.0), rng.uniform(-math.pi, math.pi))
        goal = (gx, gy, rng.uniform(-math.pi, math.pi))
        obstacles = np.array(_walls() + _ring(gx, gy, 3.5) + _random_boxes(rng, 3, [start[:2], goal[:2]]))
        t0 = time.perf_counter()
        plan = planner.plan_scene(Scene(W, H, obstacles, start, (goal,)))
        assert not plan.found and plan.poses == []
        assert plan.reason in {"unreachable", "goal_blocked", "start_blocked"}, plan.reason
        assert time.perf_counter() - t0 < 1.0  # no search: the holonomic grid already says so


def test_a_gap_too_narrow_for_the_car_ends_within_the_expansion_bound(planner: HybridAStarPlanner) -> None:
    # 2.2 m: wide enough for the heuristic's disc (1.54 m), too narrow for the car (1.93 m + 2 x 0.32 m margin),
    # so only the search itself can find out, and it must stop at its bound.
    start, goal = (5.0, 15.0, 0.0), (13.5, 15.0, 0.0)
    obstacles = np.array(_walls() + _ring(15.0, 15.0, 3.5, gap=2.2))
    plan = planner.plan_scene(Scene(W, H, obstacles, start, (goal,)))
    assert not plan.found
    assert plan.reason in {"exhausted", "expansion_limit"} and plan.expansions <= CFG.max_expansions


def test_random_maps_end_in_a_path_or_a_reason_and_paths_keep_the_margin(planner: HybridAStarPlanner) -> None:
    rng = np.random.default_rng(1)
    found = 0
    for _ in range(30):
        start = (rng.uniform(5.0, 8.0), rng.uniform(5.0, 25.0), rng.uniform(-math.pi, math.pi))
        goal = (rng.uniform(20.0, 25.0), rng.uniform(5.0, 25.0), rng.uniform(-math.pi, math.pi))
        obstacles = np.array(_walls() + _random_boxes(rng, int(rng.integers(0, 6)), [start[:2], goal[:2]]))
        scene = Scene(W, H, obstacles, start, (goal,))
        plan = planner.plan_scene(scene)
        assert plan.found or plan.reason in NO_PATH
        assert plan.expansions <= CFG.max_expansions
        if plan.found:
            found += 1
            poses = np.array([p[:3] for p in plan.poses])
            assert np.hypot(*(poses[-1, :2] - goal[:2])) < 1e-6
            field_ = clearance_field(obstacles, W, H, CFG.field_resolution_m)
            assert (planner._poses_clearance(FlatField(field_), poses) > planner._clearance).all()
    assert found >= 20  # open maps: most connect


def test_the_time_bound_holds(planner: HybridAStarPlanner) -> None:
    timed = HybridAStarPlanner(HybridAStarConfig(rs_table_half_width_m=8.0, max_expansions=10**9, time_limit_s=0.2))
    start, goal = (5.0, 15.0, 0.0), (13.5, 15.0, 0.0)
    plan = timed.plan_scene(Scene(W, H, np.array(_walls() + _ring(15.0, 15.0, 3.5, gap=2.2)), start, (goal,)))
    assert not plan.found and plan.reason in {"time_limit", "exhausted"}
    assert plan.plan_time_s < 0.2 + 0.5  # checked every 64 expansions (~0.1 s on a loaded 2-core machine)
