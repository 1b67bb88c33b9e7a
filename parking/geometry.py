"""Small planar-geometry helpers (oriented rectangles, polygon overlap) in metres and radians."""

from __future__ import annotations

import math

import numpy as np


def rect_corners(cx: float, cy: float, yaw: float, length: float, width: float) -> np.ndarray:
    """Corners (4, 2) of an oriented rectangle, counter-clockwise, starting front-left.

    ``yaw`` is the direction of the ``length`` axis.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hw = 0.5 * length, 0.5 * width
    local = ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))
    return np.array([(cx + c * x - s * y, cy + s * x + c * y) for x, y in local], dtype=np.float64)


def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def axis_error(yaw: float, axis_yaw: float, symmetric: bool) -> float:
    """Unsigned angle [rad] between a heading and an axis; with ``symmetric`` the axis has no direction."""
    err = abs(wrap_angle(yaw - axis_yaw))
    if symmetric and err > 0.5 * math.pi:
        err = math.pi - err
    return err


def polygons_overlap(poly: np.ndarray, others: np.ndarray) -> np.ndarray:
    """Separating-axis test of one convex polygon (K, 2) against M convex quads (M, 4, 2).

    Returns a bool array (M,): True where they overlap (touching counts as overlap). Vectorized because the
    spawn sampler runs it against every wall and NPV for every candidate pose.
    """
    if others.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    # Axes: normals of the polygon's edges (shared by all M) and of each quad's edges.
    k = poly.shape[0]
    e_p = poly[[*range(1, k), 0]] - poly  # (K, 2) edge vectors
    ax_p = np.stack([-e_p[:, 1], e_p[:, 0]], axis=1)  # (K, 2)
    e_o = others[:, [1, 2, 3, 0]] - others  # (M, 4, 2)
    ax_o = np.stack([-e_o[..., 1], e_o[..., 0]], axis=2)  # (M, 4, 2)
    axes = np.concatenate([np.broadcast_to(ax_p, (others.shape[0],) + ax_p.shape), ax_o], axis=1)  # (M, A, 2)
    proj_p = np.einsum("mad,kd->mak", axes, poly)  # (M, A, K)
    proj_o = np.einsum("mad,mkd->mak", axes, others)  # (M, A, 4)
    separated = (proj_p.max(axis=2) < proj_o.min(axis=2)) | (proj_o.max(axis=2) < proj_p.min(axis=2))
    return ~separated.any(axis=1)


def points_in_rect(points: np.ndarray, cx: float, cy: float, yaw: float, length: float, width: float) -> bool:
    """Whether all points (N, 2) lie inside the oriented rectangle (boundary included)."""
    c, s = math.cos(yaw), math.sin(yaw)
    dx = points[:, 0] - cx
    dy = points[:, 1] - cy
    lon = c * dx + s * dy
    lat = -s * dx + c * dy
    return bool(np.all(np.abs(lon) <= 0.5 * length) and np.all(np.abs(lat) <= 0.5 * width))


def polygon_edges(polys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edge start points and edge vectors of M closed polygons (M, K, 2), flattened to (M*K, 2) each."""
    a = polys.reshape(-1, 2)
    b = np.roll(polys, -1, axis=1).reshape(-1, 2)
    return a.copy(), b - a
