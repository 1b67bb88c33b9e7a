"""Lidar: exact distances against known geometry and against pymunk's own segment queries."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

from parking.layouts import build_geometry
from parking.lidar import Lidar


def _box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[(x0, y1), (x0, y0), (x1, y0), (x1, y1)]], dtype=np.float64)


def test_ray_reads_exact_distance_to_a_wall() -> None:
    lid = Lidar(n_rays=4, range_m=5.0)  # rays at 0°, 90°, 180°, 270° of the heading
    lid.set_polygons(_box(3.0, -10.0, 4.0, 10.0))  # wall face at x = 3
    d = lid.scan(0.25, 0.0, 0.0)
    assert d[0] == pytest.approx(2.75, abs=1e-9)
    assert d[1] == d[2] == d[3] == 5.0  # nothing else in range
    # Oblique ray at 30° to the wall normal: distance 2.75 / cos(30°).
    d = lid.scan(0.25, 0.0, math.radians(30.0))
    assert d[0] == pytest.approx(2.75 / math.cos(math.radians(30.0)), abs=1e-9)
    # Heading rotates the rays: facing -x the wall is behind (ray index 2).
    d = lid.scan(0.25, 0.0, math.pi)
    assert d[2] == pytest.approx(2.75, abs=1e-9) and d[0] == 5.0


def test_out_of_range_and_parallel_rays() -> None:
    lid = Lidar(n_rays=8, range_m=5.0)
    lid.set_polygons(_box(6.0, -1.0, 7.0, 1.0))  # 6 m away: beyond range
    assert np.all(lid.scan(0.0, 0.0, 0.0) == 5.0)
    lid.set_polygons(_box(-10.0, 2.0, 10.0, 3.0))  # the 0° ray runs parallel to the face y = 2
    d = lid.scan(0.0, 0.0, 0.0)
    assert d[0] == 5.0 and d[2] == pytest.approx(2.0, abs=1e-9)  # index 2 = 90°
    assert np.all(np.isfinite(d))
    # A ray collinear with an edge (sensor on the edge's line) reads the corner, not 0.
    lid.set_polygons(_box(3.0, 2.0, 10.0, 3.0))
    assert lid.scan(0.0, 2.0, 0.0)[0] == pytest.approx(3.0, abs=1e-9)


def test_nearest_of_several_obstacles_wins_and_ray_count_is_configurable() -> None:
    lid = Lidar(n_rays=36, range_m=5.0)
    assert lid.scan(0.0, 0.0, 0.0).shape == (36,)
    lid.set_polygons(np.concatenate([_box(2.0, -0.5, 2.5, 0.5), _box(4.0, -3.0, 4.5, 3.0)]))
    assert lid.scan(0.0, 0.0, 0.0)[0] == pytest.approx(2.0, abs=1e-9)


def test_matches_pymunk_segment_queries_in_a_real_layout() -> None:
    """Exact agreement with pymunk on walls and car boxes, for random sensor poses outside obstacles."""
    geom = build_geometry("perpendicular")
    rng = np.random.default_rng(0)
    npvs = np.array([geom.slots[i].corners for i in rng.choice(len(geom.slots), 20, replace=False)])
    polys = np.concatenate([geom.walls, npvs])
    space = pymunk.Space()
    shapes = [pymunk.Poly(space.static_body, [tuple(p) for p in poly]) for poly in polys]
    space.add(*shapes)
    lid = Lidar(61, 5.0)
    lid.set_polygons(polys)
    checked = 0
    while checked < 40:
        x, y, yaw = rng.uniform(0.5, 49.5), rng.uniform(0.5, 49.5), rng.uniform(-math.pi, math.pi)
        if any(s.point_query((x, y)).distance <= 0 for s in shapes):
            continue
        checked += 1
        d = lid.scan(x, y, yaw)
        for i, a in enumerate(lid.angles):
            end = (x + 5 * math.cos(a + yaw), y + 5 * math.sin(a + yaw))
            hits = [s.segment_query((x, y), end, 0) for s in shapes]
            ref = min([5.0] + [h.alpha * 5.0 for h in hits if h is not None and h.shape is not None])
            assert d[i] == pytest.approx(ref, abs=1e-9)
