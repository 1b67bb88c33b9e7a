"""Reeds-Shepp curves (CSC and CCC families, 24 of the 48 words) for the Hybrid A* goal shot.

Formulas after Reeds & Shepp (1990) in the usual normalised form (unit turning radius, start at the
origin). Every candidate is integrated and kept only if it really ends at the goal, so a word missing from
the subset can only make the shot fail (the search then goes on), never produce a wrong path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

_TAU = 2.0 * math.pi


def _mod2pi(a: float) -> float:
    """Angle in [-pi, pi)."""
    return (a + math.pi) % _TAU - math.pi


def _polar(x: float, y: float) -> tuple[float, float]:
    return math.hypot(x, y), math.atan2(y, x)


@dataclass(frozen=True)
class RSPath:
    """Segments as (kind, signed length in metres): kind 'L', 'R' or 'S'; negative length = reverse."""

    segments: tuple[tuple[str, float], ...]

    @property
    def length(self) -> float:
        """Total path length [m]."""
        return sum(abs(s) for _, s in self.segments)


def _lsl(x: float, y: float, phi: float) -> tuple[float, float, float] | None:
    u, t = _polar(x - math.sin(phi), y - 1.0 + math.cos(phi))
    if t >= 0.0:
        v = _mod2pi(phi - t)
        if v >= 0.0:
            return t, u, v
    return None


def _lsr(x: float, y: float, phi: float) -> tuple[float, float, float] | None:
    u1, t1 = _polar(x + math.sin(phi), y - 1.0 - math.cos(phi))
    u1 *= u1
    if u1 >= 4.0:
        u = math.sqrt(u1 - 4.0)
        theta = math.atan2(2.0, u)
        t = _mod2pi(t1 + theta)
        v = _mod2pi(t - phi)
        if t >= 0.0 and v >= 0.0:
            return t, u, v
    return None


def _lrl(x: float, y: float, phi: float) -> tuple[float, float, float] | None:
    u1, t1 = _polar(x - math.sin(phi), y - 1.0 + math.cos(phi))
    if u1 <= 4.0:
        u = -2.0 * math.asin(0.25 * u1)
        t = _mod2pi(t1 + 0.5 * u + math.pi)
        v = _mod2pi(phi - t + u)
        if t >= 0.0 and u <= 0.0:
            return t, u, v
    return None


def _words(x: float, y: float, phi: float) -> list[tuple[tuple[str, str, str], tuple[float, float, float]]]:
    """All CSC / CCC candidates in normalised coordinates: (kinds, normalised signed lengths)."""
    out = []
    flips = ((1, 1), (-1, 1), (1, -1), (-1, -1))  # (timeflip, reflect)
    for fn, kinds in ((_lsl, ("L", "S", "L")), (_lsr, ("L", "S", "R")), (_lrl, ("L", "R", "L"))):
        for tf, rf in flips:
            res = fn(tf * x, rf * y, tf * rf * phi)
            if res is None:
                continue
            ks = tuple({"L": "R", "R": "L", "S": "S"}[k] for k in kinds) if rf < 0 else kinds
            out.append((ks, tuple(tf * s for s in res)))
    # CCC "backwards": the LRL word from the goal to the start, reversed.
    xb = x * math.cos(phi) + y * math.sin(phi)
    yb = x * math.sin(phi) - y * math.cos(phi)
    for tf, rf in flips:
        res = _lrl(tf * xb, rf * yb, tf * rf * phi)
        if res is None:
            continue
        ks = ("L", "R", "L") if rf > 0 else ("R", "L", "R")
        t, u, v = (tf * s for s in res)
        out.append((ks, (v, u, t)))
    return out


def integrate(start: tuple[float, float, float], path: RSPath, radius: float,
              step: float | None = None) -> list[tuple[float, float, float, bool]]:
    """Poses (x, y, yaw, reverse) along ``path`` every ``step`` metres (and at segment ends)."""
    x, y, yaw = start
    pts = [(x, y, yaw, path.segments[0][1] < 0 if path.segments else False)]
    for kind, length in path.segments:
        if length == 0.0:
            continue
        n = max(1, math.ceil(abs(length) / step)) if step else 1
        ds = length / n
        for _ in range(n):
            if kind == "S":
                x += ds * math.cos(yaw)
                y += ds * math.sin(yaw)
            else:
                k = 1.0 if kind == "L" else -1.0
                dyaw = k * ds / radius
                x += radius * k * (math.sin(yaw + dyaw) - math.sin(yaw))
                y -= radius * k * (math.cos(yaw + dyaw) - math.cos(yaw))
                yaw += dyaw
            pts.append((x, y, yaw, length < 0))
    return pts


def shortest_paths(start: tuple[float, float, float], goal: tuple[float, float, float],
                   radius: float) -> list[RSPath]:
    """Verified Reeds-Shepp candidates from ``start`` to ``goal`` (rear-axle poses), shortest first."""
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    c, s = math.cos(start[2]), math.sin(start[2])
    x = (c * dx + s * dy) / radius
    y = (-s * dx + c * dy) / radius
    phi = _mod2pi(goal[2] - start[2])
    paths = []
    for kinds, lengths in _words(x, y, phi):
        path = RSPath(tuple((k, radius * v) for k, v in zip(kinds, lengths, strict=True) if abs(v) > 1e-9))
        if not path.segments:
            continue
        end = integrate(start, path, radius)[-1]
        if math.hypot(end[0] - goal[0], end[1] - goal[1]) < 1e-6 and abs(_mod2pi(end[2] - goal[2])) < 1e-6:
            paths.append(path)
    paths.sort(key=lambda p: p.length)
    return paths
