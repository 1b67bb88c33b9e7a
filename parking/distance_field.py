"""Clearance map of a lot: distance from each grid cell to the nearest wall or parked car.

Shared by the Hybrid A* planner (collision checks, its 2D heuristic) and the free-space path guidance of the
reward (``parking.guidance``).
"""

from __future__ import annotations

import math

import numpy as np


class DistanceField:
    """Distance [m] from grid cell centres to the nearest obstacle, capped at ``cap_m``; 0 inside obstacles.

    The lot's walls are the four boxes around the rectangle (``layouts._walls``), so their distance is
    min(x, W - x, y, H - y); each parked car only changes cells within ``cap_m`` of its box, computed in a
    local window. ~20 ms for a 50 x 50 m lot at 10 cm with 20 cars.
    """

    def __init__(self, npv_polygons: np.ndarray, width: float, height: float, resolution: float,
                 cap_m: float = 3.0) -> None:
        self.res = resolution
        self.nx = int(math.ceil(width / resolution))
        self.ny = int(math.ceil(height / resolution))
        xs = (np.arange(self.nx) + 0.5) * resolution
        ys = (np.arange(self.ny) + 0.5) * resolution
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        grid = np.minimum(np.minimum(gx, width - gx), np.minimum(gy, height - gy))
        np.minimum(grid, cap_m, out=grid)
        for poly in npv_polygons:
            lo = np.floor((poly.min(axis=0) - cap_m) / resolution).astype(int)
            hi = np.ceil((poly.max(axis=0) + cap_m) / resolution).astype(int)
            i0, j0 = max(lo[0], 0), max(lo[1], 0)
            i1, j1 = min(hi[0], self.nx), min(hi[1], self.ny)
            if i0 >= i1 or j0 >= j1:
                continue
            q = np.stack([gx[i0:i1, j0:j1], gy[i0:i1, j0:j1]], axis=-1)[..., None, :]  # (a, b, 1, 2)
            a = poly
            e = np.roll(poly, -1, axis=0) - poly
            t = np.clip(((q - a) * e).sum(-1) / (e * e).sum(-1), 0.0, 1.0)
            d = np.linalg.norm(q - (a + t[..., None] * e), axis=-1).min(axis=-1)
            cross = e[:, 0] * (q[..., 1] - a[:, 1]) - e[:, 1] * (q[..., 0] - a[:, 0])
            inside = np.all(cross >= 0, axis=-1) | np.all(cross <= 0, axis=-1)
            d[inside] = 0.0
            np.minimum(grid[i0:i1, j0:j1], d, out=grid[i0:i1, j0:j1])
        self.grid = grid

    def lookup(self, pts: np.ndarray) -> np.ndarray:
        """Distance at the cells holding ``pts`` (..., 2); 0 outside the grid."""
        ix = np.floor(pts[..., 0] / self.res).astype(np.int64)
        iy = np.floor(pts[..., 1] / self.res).astype(np.int64)
        ok = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        if ok.all():
            return self.grid[ix, iy]
        out = np.zeros(ix.shape)
        out[ok] = self.grid[ix[ok], iy[ok]]
        return out
