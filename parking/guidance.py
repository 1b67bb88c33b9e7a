"""The route to the target: the shortest path a car fits through (``reward.guidance``, ``obs.path_ahead``).

Table 4.11's dense terms measure the straight line to the target: the heading term pays, every decision,
for pointing at the target. Across a parking row that line runs through parked cars, and the best agents
here collide mostly there, crossing the rows (``parking/README.md``). With ``"free_space_path"`` the same
two terms use the shortest path through free space instead: its length, and the bearing to a point a few
metres ahead on it, so driving round a full row along the aisle is not charged as pointing away.
``obs.path_ahead`` shows the agent that point and the path's length, as a parking assistant's map would.

The path is an 8-connected Dijkstra from the target over grid cells whose clearance to walls and parked
cars is at least half the car's width (a car centred there fits sideways), computed once per episode.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

_NEIGHBOURS = ((1, 0), (0, 1), (1, 1), (1, -1))  # each undirected 8-neighbour edge once


@functools.lru_cache(maxsize=8)
def _grid_edges(nx: int, ny: int, res: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every directed 8-neighbour edge of the grid (from, to, length), sorted by the cell it leaves."""
    idx = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, weights = [], [], []
    for dx, dy in _NEIGHBOURS:
        a = (slice(0, nx - dx), slice(max(0, -dy), ny - max(0, dy)))
        b = (slice(dx, nx), slice(max(0, dy), ny - max(0, -dy)))
        for u, v in ((idx[a].ravel(), idx[b].ravel()), (idx[b].ravel(), idx[a].ravel())):
            rows.append(u)
            cols.append(v)
            weights.append(np.full(u.size, res * math.hypot(dx, dy)))
    r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
    order = np.argsort(r, kind="stable")
    return r[order], c[order], w[order]


def grid_dijkstra(free: np.ndarray, source: tuple[int, int], res: float,
                  cell_cost: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """8-connected path lengths [m] from ``source`` through the ``free`` cells of an (nx, ny) grid.

    Returns the flat arrays of lengths (inf where unreachable) and of each cell's predecessor towards the
    source (negative at the source and where unreachable). ``source`` counts as free. ``cell_cost`` (nx, ny),
    ≥ 1, multiplies each edge's length by the mean cost of its two cells: the lengths are then costs.
    """
    nx, ny = free.shape
    flat = free.ravel().copy()
    flat[source[0] * ny + source[1]] = True
    rows, cols, weights = _grid_edges(nx, ny, res)
    keep = flat[rows] & flat[cols]
    rows, cols, weights = rows[keep], cols[keep], weights[keep]
    if cell_cost is not None:
        cost = cell_cost.ravel()
        weights = weights * 0.5 * (cost[rows] + cost[cols])
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=nx * ny))])
    graph = csr_matrix((weights, cols, indptr), shape=(nx * ny, nx * ny))
    return dijkstra(graph, directed=True, indices=source[0] * ny + source[1], return_predecessors=True)


def grid_distances(free: np.ndarray, sources: list[tuple[int, int]], res: float) -> np.ndarray:
    """8-connected path length [m] from each cell of an (nx, ny) grid to the nearest of ``sources`` through the
    ``free`` cells (flat, inf where unreachable): one multi-source Dijkstra, the minimum of :func:`grid_dijkstra`
    from each source alone (every source counts as free)."""
    nx, ny = free.shape
    flat = free.ravel().copy()
    idx = sorted({i * ny + j for i, j in sources})
    flat[idx] = True
    rows, cols, weights = _grid_edges(nx, ny, res)
    keep = flat[rows] & flat[cols]
    rows, cols, weights = rows[keep], cols[keep], weights[keep]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=nx * ny))])
    graph = csr_matrix((weights, cols, indptr), shape=(nx * ny, nx * ny))
    return dijkstra(graph, directed=True, indices=idx, min_only=True)


def _tree_lengths(pred: np.ndarray, nx: int, ny: int, res: float) -> np.ndarray:
    """Each cell's length [m] along its predecessor chain to the root (pointer doubling, no Python loop)."""
    idx = np.arange(nx * ny)
    has = pred >= 0
    ptr = np.where(has, pred, idx)
    di, dj = np.divmod(ptr, ny)
    ci, cj = np.divmod(idx, ny)
    length = res * np.hypot(di - ci, dj - cj)
    while (ptr != ptr[ptr]).any():
        length = length + length[ptr]
        ptr = ptr[ptr]
    return length


def _clearance(npv_polygons: np.ndarray, width: float, height: float, nx: int, ny: int, res: float,
               cap_m: float) -> np.ndarray:
    """Squared distance from each cell centre to the nearest wall or parked car's rectangle, capped at cap_m²."""
    xs = (np.arange(nx) + 0.5) * res
    ys = (np.arange(ny) + 0.5) * res
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    wall = np.minimum(np.minimum(np.minimum(gx, width - gx), np.minimum(gy, height - gy)), cap_m)
    d2 = np.maximum(wall, 0.0) ** 2
    if len(npv_polygons):
        # Each car reaches only a window around it: cells of its bounding box grown by the cap.
        polys = np.asarray(npv_polygons, dtype=float)  # (n, 4, 2) rectangles, corners in order
        centre = polys.mean(axis=1)
        e1, e2 = polys[:, 1] - polys[:, 0], polys[:, 2] - polys[:, 1]
        half1, half2 = 0.5 * np.linalg.norm(e1, axis=1), 0.5 * np.linalg.norm(e2, axis=1)
        u1, u2 = e1 / (2 * half1[:, None]), e2 / (2 * half2[:, None])
        lo = np.floor((polys.min(axis=1) - cap_m) / res).astype(int)
        k = int(np.ceil((polys.max(axis=1) - polys.min(axis=1)).max() / res + 2 * cap_m / res)) + 2
        ii = lo[:, :1, None] + np.arange(k)[None, :, None]  # (n, k, 1)
        jj = lo[:, 1:, None] + np.arange(k)[None, None, :]  # (n, 1, k)
        px = (ii + 0.5) * res - centre[:, :1, None]
        py = (jj + 0.5) * res - centre[:, 1:, None]
        out1 = np.maximum(np.abs(px * u1[:, :1, None] + py * u1[:, 1:, None]) - half1[:, None, None], 0.0)
        out2 = np.maximum(np.abs(px * u2[:, :1, None] + py * u2[:, 1:, None]) - half2[:, None, None], 0.0)
        ii, jj = np.broadcast_arrays(ii, jj)
        car = out1 * out1 + out2 * out2
        near = (car < cap_m**2) & (ii >= 0) & (ii < nx) & (jj >= 0) & (jj < ny)
        np.minimum.at(d2, (ii[near], jj[near]), car[near])
    return d2


class PathGuide:
    """Per-cell path length to the target and the point ``lookahead_m`` further along the path."""

    def __init__(self, npv_polygons: np.ndarray, width: float, height: float, target_xy: tuple[float, float],
                 clearance_m: float, resolution_m: float, lookahead_m: float, narrow_weight: float = 0.0,
                 narrow_margin_m: float = 1.0) -> None:
        self.res = resolution_m
        nx, ny = int(math.ceil(width / resolution_m)), int(math.ceil(height / resolution_m))
        self.nx, self.ny = nx, ny
        ti = min(max(int(target_xy[0] / resolution_m), 0), nx - 1)
        tj = min(max(int(target_xy[1] / resolution_m), 0), ny - 1)
        # Each metre through a cell with less than narrow_margin_m to spare beyond clearance_m costs up to
        # 1 + narrow_weight metres, so the route keeps to the aisles unless a gap saves that much. The
        # distance it reports stays the route's length in metres.
        reach = clearance_m + (narrow_margin_m if narrow_weight > 0 else 0.0)
        d2 = _clearance(npv_polygons, width, height, nx, ny, resolution_m, reach)
        free = d2 >= clearance_m**2
        if narrow_weight > 0:
            cost = 1.0 + narrow_weight * np.clip((reach - np.sqrt(d2)) / narrow_margin_m, 0.0, 1.0)
            cost_to_go, pred = grid_dijkstra(free, (ti, tj), resolution_m, cost)
            dist = np.where(np.isfinite(cost_to_go), _tree_lengths(pred, nx, ny, resolution_m), np.inf)
        else:
            dist, pred = grid_dijkstra(free, (ti, tj), resolution_m)
        reachable = np.isfinite(dist)
        # The cell ``lookahead_m`` further along the path (the target's cell once the path is shorter).
        ahead = np.arange(nx * ny)
        for _ in range(max(1, round(lookahead_m / resolution_m))):
            nxt = pred[ahead]
            ahead = np.where(nxt >= 0, nxt, ahead)
        centres = (np.stack(np.unravel_index(ahead, (nx, ny)), axis=-1) + 0.5) * resolution_m
        centres[ahead == ti * ny + tj] = target_xy
        # Cells off the free space (the ego's centre closer than half its width to a car or wall, or an
        # enclosed pocket) take their nearest reachable cell's values, plus the straight step to it.
        step, (ni, nj) = ndimage.distance_transform_edt(~reachable.reshape(nx, ny), return_indices=True)
        nearest = (ni * ny + nj).ravel()
        self.distance = dist[nearest].reshape(nx, ny) + step * resolution_m
        self.ahead = centres[nearest].reshape(nx, ny, 2)

    def query(self, x: float, y: float) -> tuple[float, float, float]:
        """(path length [m], ahead point x, ahead point y) for the ego's centre at (x, y)."""
        i = min(max(int(x / self.res), 0), self.nx - 1)
        j = min(max(int(y / self.res), 0), self.ny - 1)
        ax, ay = self.ahead[i, j]
        return float(self.distance[i, j]), float(ax), float(ay)
