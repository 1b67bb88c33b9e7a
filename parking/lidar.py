"""360° planar lidar: exact ray-segment intersection, vectorized over rays and segments.

One scan is a handful of numpy operations on a (rays x nearby segments) array; segments whose bounding box
is farther than the range are culled first. No Python loop over rays (pymunk-facts.md: ~30 µs per scan vs
~100 µs for a loop of pymunk segment queries at 61 rays). Obstacles are polygon outlines (walls and car
boxes); they are radius-0 lines, exactly what the pymunk shapes are.
"""

from __future__ import annotations

import numpy as np

from parking.geometry import polygon_edges


class Lidar:
    """Ray caster against a fixed set of segments (reset when the obstacles change).

    Culling: the plane is cut into square cells of half the range; for the cell holding the sensor, the
    segments whose bounding box comes within ``range_m`` of the cell are computed once per obstacle set and
    cached, so a scan is one dict lookup plus the (rays x candidates) intersection.
    """

    def __init__(self, n_rays: int = 61, range_m: float = 5.0) -> None:
        self.n_rays = int(n_rays)
        self.range_m = float(range_m)
        # Ray angles relative to the vehicle heading, evenly over 360°, first ray straight ahead.
        self.angles = np.arange(self.n_rays, dtype=np.float64) * (2.0 * np.pi / self.n_rays)
        self._cell = 0.5 * self.range_m
        self._no_hit = np.full(self.n_rays, self.range_m)
        self.set_segments(np.zeros((0, 2)), np.zeros((0, 2)))

    def set_segments(self, starts: np.ndarray, vectors: np.ndarray) -> None:
        """Set obstacle segments: start points (S, 2) and edge vectors (S, 2)."""
        a = np.ascontiguousarray(starts, dtype=np.float64).reshape(-1, 2)
        e = np.ascontiguousarray(vectors, dtype=np.float64).reshape(-1, 2)
        ends = a + e
        self._seg = np.stack([a[:, 0], a[:, 1], e[:, 0], e[:, 1]])  # (4, S)
        self._lo = np.minimum(a, ends)
        self._hi = np.maximum(a, ends)
        self._cache: dict[tuple[int, int], np.ndarray | None] = {}

    def set_polygons(self, polygons: np.ndarray) -> None:
        """Set obstacles from closed polygons (M, K, 2) (every edge becomes a segment)."""
        if len(polygons) == 0:
            self.set_segments(np.zeros((0, 2)), np.zeros((0, 2)))
            return
        a, e = polygon_edges(np.asarray(polygons, dtype=np.float64))
        self.set_segments(a, e)

    def _candidates(self, key: tuple[int, int]) -> tuple | None:
        c, r = self._cell, self.range_m
        x0, y0 = key[0] * c - r, key[1] * c - r
        x1, y1 = x0 + c + 2 * r, y0 + c + 2 * r
        lo, hi = self._lo, self._hi
        m = (hi[:, 0] >= x0) & (lo[:, 0] <= x1) & (hi[:, 1] >= y0) & (lo[:, 1] <= y1)
        if not m.any():
            self._cache[key] = None
            return None
        ax, ay, ex, ey = (np.ascontiguousarray(row[m])[:, None] for row in self._seg)
        # Stacked so one broadcast gives both d x e (rows :S) and d x a (rows S:) for all rays.
        p = np.concatenate([ey, ay])
        q = np.concatenate([ex, ax])
        cand = (len(ax), p, q, ax, ay, ex, ey)
        self._cache[key] = cand
        return cand

    def scan(self, x: float, y: float, yaw: float) -> np.ndarray:
        """Distances [m] (n_rays,) from (x, y) along each ray; ``range_m`` where nothing is hit."""
        key = (int(x // self._cell), int(y // self._cell))
        try:
            cand = self._cache[key]
        except KeyError:
            cand = self._candidates(key)
        r = self.range_m
        if cand is None:
            return self._no_hit.copy()
        n_seg, p, q, ax, ay, ex, ey = cand
        ang = self.angles + yaw
        dx = np.cos(ang)  # (N,)
        dy = np.sin(ang)
        # Ray s + t d, segment a + u e (a relative to the sensor s):
        #   t = (a x e) / (d x e),   u = (a x d) / (d x e) = -(d x a) / (d x e).
        rows = p * dx - q * dy  # (2S, N): d x e, then d x a_world
        rows[n_seg:] -= dx * y - dy * x  # d x (a_world - s)
        cross = rows[:n_seg]
        inv = 1.0 / (cross + 1e-300)  # no division warning for rays parallel to a segment ...
        t = ((ax - x) * ey - (ay - y) * ex) * inv
        neg_u = rows[n_seg:] * inv
        # ... which are then dropped explicitly (a collinear ray would otherwise "hit" at t = 0).
        t = np.where((t >= 0.0) & (neg_u <= 0.0) & (neg_u >= -1.0) & (cross != 0.0), t, r)
        out = t.min(axis=0)
        np.minimum(out, r, out=out)
        return out
