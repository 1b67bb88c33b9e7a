"""Hybrid A*'s batched checks give the scalar ones' answers: the search's speed-ups (docs/findings.md, "Hybrid A*
speed") must not change what a plan is."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import parking
from parking.planning import HybridAStarConfig, HybridAStarPlanner
from parking.planning.hybrid_astar import FlatField, clearance_field
from parking.planning.reeds_shepp import RSPath, sample, sample_batch, scalar_candidates


@pytest.fixture(scope="module")
def lot() -> tuple[HybridAStarPlanner, object, float, float]:
    env = gym.make(parking.ENV_IDS["parallel"])
    env.reset(seed=1_000_136)
    planner = HybridAStarPlanner(vehicle=env.unwrapped.config.vehicle)
    scene = planner.scene(env)
    env.close()
    field_ = clearance_field(scene.obstacles, scene.width_m, scene.height_m, planner.cfg.field_resolution_m)
    return planner, field_, scene.width_m, scene.height_m


def outline_clearance(planner: HybridAStarPlanner, field_, poses: np.ndarray) -> np.ndarray:
    """The reference: each pose's car outline placed one pose at a time and looked up in the distance field."""
    out = []
    for x, y, yaw in poses:
        c, s = math.cos(yaw), math.sin(yaw)
        ox, oy = planner._outline[:, 0], planner._outline[:, 1]
        out.append(field_.lookup(np.stack([x + c * ox - s * oy, y + s * ox + c * oy], axis=1)).min())
    return np.array(out)


def test_flat_lookup_is_the_fields_lookup_inside_and_outside_the_grid(lot) -> None:
    _, field_, w, h = lot
    rng = np.random.default_rng(0)
    pts = np.c_[rng.uniform(-3.0, w + 3.0, 20_000), rng.uniform(-3.0, h + 3.0, 20_000)]
    flat = FlatField(field_)
    assert np.array_equal(flat.lookup(pts[:, 0], pts[:, 1]), field_.lookup(pts))


def test_batched_primitive_check_agrees_with_the_scalar_one_on_random_poses(lot) -> None:
    planner, field_, w, h = lot
    flat = FlatField(field_)
    rng = np.random.default_rng(1)
    rel = planner._rel
    blocked = free = 0
    for _ in range(2_000):
        x, y, yaw = rng.uniform(0.0, w), rng.uniform(0.0, h), rng.uniform(-math.pi, math.pi)
        c, s = math.cos(yaw), math.sin(yaw)
        poses = np.stack([x + c * rel[..., 0] - s * rel[..., 1], y + s * rel[..., 0] + c * rel[..., 1],
                          yaw + rel[..., 2]], axis=-1)
        for clearance in (planner._clearance, 0.1):
            scalar = (outline_clearance(planner, field_, poses.reshape(-1, 3)) > clearance).reshape(
                rel.shape[:2]).all(axis=1)
            batched = planner._prims_free(flat, x, y, yaw, clearance)
            assert np.array_equal(scalar, batched)
            free += int(batched.sum())
            blocked += int((~batched).sum())
    assert free > 1_000 and blocked > 1_000  # both answers exercised


def test_batched_outline_clearance_is_the_scalar_one(lot) -> None:
    planner, field_, w, h = lot
    rng = np.random.default_rng(2)
    poses = np.c_[rng.uniform(-1.0, w + 1.0, 500), rng.uniform(-1.0, h + 1.0, 500), rng.uniform(-4, 4, 500)]
    d = planner._poses_clearance(FlatField(field_), poses)
    assert np.array_equal(d, outline_clearance(planner, field_, poses))


def test_sample_batch_gives_samples_poses_path_by_path() -> None:
    rng = np.random.default_rng(3)
    r = 5.07
    for _ in range(200):
        start = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi))
        x, y, phi = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-math.pi, math.pi)
        paths = [RSPath(tuple((k, r * v) for k, v in zip(kinds, lens, strict=False) if abs(v) > 1e-9))
                 for kinds, lens in scalar_candidates(x, y, phi)][:6]
        paths = [p for p in paths if p.segments]
        poses, firsts = sample_batch(start, paths, r, 0.5)
        bounds = [*firsts.tolist(), len(poses)]
        for p, a, b in zip(paths, bounds, bounds[1:], strict=False):
            ref = sample(start, p, r, 0.5)[1:, :3]
            assert poses[a:b].shape == ref.shape
            assert np.abs(poses[a:b] - ref).max() < 1e-9


def test_shot_radius_defaults_to_the_shot_interval_in_metres() -> None:
    env = gym.make(parking.ENV_IDS["parallel"])
    env.reset(seed=1_000_092)
    vehicle = env.unwrapped.config.vehicle
    plans = {}
    for radius in (None, 6.0, 3.0):
        cfg = HybridAStarConfig(shot_every=6, shot_radius_m=radius, time_limit_s=math.inf)
        plans[radius] = HybridAStarPlanner(cfg, vehicle=vehicle).plan(env)
    env.close()
    same, other = plans[None], plans[6.0]
    assert same.found and (same.expansions, same.info["shots"], same.poses) == (
        other.expansions, other.info["shots"], other.poses)
    assert plans[3.0].info["shots"] != same.info["shots"]  # the radius is what ties the shots near the goal
