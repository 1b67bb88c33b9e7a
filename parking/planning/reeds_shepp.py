"""Reeds-Shepp curves, all five families (CSC, CCC, CCCC, CCSC, CCSCC), vectorised over pose pairs.

Formulas after Reeds & Shepp (1990), "Optimal paths for a car that goes both forwards and backwards",
Pacific J. Math. 145(2), §8, in the normalised form (unit turning radius, start at the origin) and with the
corrections OMPL's ``ReedsSheppStateSpace`` makes to the paper's typos in 8.3/8.4 and 8.11: 12 formulas,
each applied to the pose, its time-flip, its reflection and both (and CCC/CCSC also backwards), 44 words
that between them contain the shortest path of every pair (the paper's 48 less 4 duplicates).

Everything takes numpy arrays of relative goal poses, so the heuristic table of ``hybrid_astar`` (~10^5
pairs) and the goal shot (two pairs) use the same code; ``sample`` gives the poses along a path, also in
numpy. ``tests/test_planning_reeds_shepp.py`` checks every candidate ends at its goal and that the shortest
lengths agree with the maintained ``rsplan`` package.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

_PI = math.pi
_HALF_PI = 0.5 * math.pi
_ZERO = 1e-10  # tolerance on the words' sign conditions (OMPL uses 10 * machine epsilon; a little looser here
# keeps boundary words such as a pure straight line on both sides of round-off)
_Arr = np.ndarray


def _mod2pi(a: _Arr) -> _Arr:
    """Angle in [-pi, pi] (OMPL's mod2pi: fmod, then one turn either way)."""
    v = np.fmod(a, 2.0 * _PI)
    v = np.where(v < -_PI, v + 2.0 * _PI, v)
    return np.where(v > _PI, v - 2.0 * _PI, v)


def _polar(x: _Arr, y: _Arr) -> tuple[_Arr, _Arr]:
    return np.hypot(x, y), np.arctan2(y, x)


def _tau_omega(u: _Arr, v: _Arr, xi: _Arr, eta: _Arr, phi: _Arr) -> tuple[_Arr, _Arr]:
    delta = _mod2pi(u - v)
    a = np.sin(u) - np.sin(delta)
    b = np.cos(u) - np.cos(delta) - 1.0
    t1 = np.arctan2(eta * a - xi * b, xi * a + eta * b)
    t2 = 2.0 * (np.cos(delta) - np.cos(v) - np.cos(u)) + 3.0
    tau = np.where(t2 < 0.0, _mod2pi(t1 + _PI), _mod2pi(t1))
    return tau, _mod2pi(tau - u + v - phi)


_Formula = Callable[[_Arr, _Arr, _Arr], tuple[_Arr, _Arr, _Arr, _Arr]]


def _lp_sp_lp(x: _Arr, y: _Arr, phi: _Arr) -> tuple[_Arr, _Arr, _Arr, _Arr]:  # 8.1
    u, t = _polar(x - np.sin(phi), y - 1.0 + np.cos(phi))
    v = _mod2pi(phi - t)
    return t, u, v, (t >= -_ZERO) & (v >= -_ZERO)


def _lp_sp_rp(x: _Arr, y: _Arr, phi: _Arr) -> tuple[_Arr, _Arr, _Arr, _Arr]:  # 8.2
    u1, t1 = _polar(x + np.sin(phi), y - 1.0 - np.cos(phi))
    u1 = u1 * u1
    u = np.sqrt(np.maximum(u1 - 4.0, 0.0))
    t = _mod2pi(t1 + np.arctan2(2.0, u))
    v = _mod2pi(t - phi)
    return t, u, v, (u1 >= 4.0) & (t >= -_ZERO) & (v >= -_ZERO)


def _lp_rm_l(x: _Arr, y: _Arr, phi: _Arr) -> tuple[_Arr, _Arr, _Arr, _Arr]:  # 8.3/8.4
    u1, theta = _polar(x - np.sin(phi), y - 1.0 + np.cos(phi))
    u = -2.0 * np.arcsin(np.clip(0.25 * u1, -1.0, 1.0))
    t = _mod2pi(theta + 0.5 * u + _PI)
    v = _mod2pi(phi - t + u)
    return t, u, v, (u1 <= 4.0) & (t >= -_ZERO) & (u <= _ZERO)


def _lp_rup_lum_rm(x: _Arr, y: _Arr, phi: _Arr) -> tuple[_Arr, _Arr, _Arr, _Arr]:  # 8.7
    xi, eta = x + np.sin(phi), y - 1.0 - np.cos(phi)
    rho = 0.25 * (2.0 + np.hypot(xi, eta))
    u = np.arccos(np.clip(rho, -1.0, 1.0))
    t, v = _tau_omega(u, -u, xi, eta, phi)
    return t, u, v, (rho <= 1.0) & (t >= -_ZERO) & (v <= _ZERO)


def _lp_rum_lum_rp(x: _Arr, y: _Arr, phi: _Arr) -> tuple[_Arr, _Arr, _Arr, _Arr]:  # 8.8
    xi, eta = x + np.sin(phi), y - 1.0 - np.cos(phi)
    rho = (20.0 - xi * xi - eta * eta) / 16.0
    u = -np.arccos(np.clip(rho, -1.0, 1.0))
    t, v = _tau_omega(u, u, xi, eta, phi)
    return t, u, v, (rho >= 0.0) & (rho <= 1.0) & (u >= -_HALF_PI) & (t >= -_ZERO) & (v >= -_ZERO)


def _lp_rm_sm_lm(x: _Arr, y: _Arr, phi: _Arr) -> tuple[_Arr, _Arr, _Arr, _Arr]:  # 8.9
    rho, theta = _polar(x - np.sin(phi), y - 1.0 + np.cos(phi))
    r = np.sqrt(np.maximum(rho * rho - 4.0, 0.0))
    u = 2.0 - r
    t = _mod2pi(theta + np.arctan2(r, -2.0))
    v = _mod2pi(phi - _HALF_PI - t)
    return t, u, v, (rho >= 2.0) & (t >= -_ZERO) & (u <= _ZERO) & (v <= _ZERO)


def _lp_rm_sm_rm(x: _Arr, y: _Arr, phi: _Arr) -> tuple[_Arr, _Arr, _Arr, _Arr]:  # 8.10
    xi, eta = x + np.sin(phi), y - 1.0 - np.cos(phi)
    rho, theta = _polar(-eta, xi)
    t, u = theta, 2.0 - rho
    v = _mod2pi(t + _HALF_PI - phi)
    return t, u, v, (rho >= 2.0) & (t >= -_ZERO) & (u <= _ZERO) & (v <= _ZERO)


def _lp_rm_s_lm_rp(x: _Arr, y: _Arr, phi: _Arr) -> tuple[_Arr, _Arr, _Arr, _Arr]:  # 8.11
    xi, eta = x + np.sin(phi), y - 1.0 - np.cos(phi)
    rho, _ = _polar(xi, eta)
    u = 4.0 - np.sqrt(np.maximum(rho * rho - 4.0, 0.0))
    t = _mod2pi(np.arctan2((4.0 - u) * xi - 2.0 * eta, -2.0 * xi + (u - 4.0) * eta))
    v = _mod2pi(t - phi)
    return t, u, v, (rho >= 2.0) & (u <= _ZERO) & (t >= -_ZERO) & (v >= -_ZERO)


# (formula, backwards, kinds, segment lengths from (t, u, v)); each word is used with the four transforms.
_H = _HALF_PI
_BASE: tuple[tuple[_Formula, bool, str, Callable[[_Arr, _Arr, _Arr], tuple]], ...] = (
    (_lp_sp_lp, False, "LSL", lambda t, u, v: (t, u, v)),
    (_lp_sp_rp, False, "LSR", lambda t, u, v: (t, u, v)),
    (_lp_rm_l, False, "LRL", lambda t, u, v: (t, u, v)),
    (_lp_rm_l, True, "LRL", lambda t, u, v: (v, u, t)),
    (_lp_rup_lum_rm, False, "LRLR", lambda t, u, v: (t, u, -u, v)),
    (_lp_rum_lum_rp, False, "LRLR", lambda t, u, v: (t, u, u, v)),
    (_lp_rm_sm_lm, False, "LRSL", lambda t, u, v: (t, -_H + 0 * t, u, v)),
    (_lp_rm_sm_rm, False, "LRSR", lambda t, u, v: (t, -_H + 0 * t, u, v)),
    (_lp_rm_sm_lm, True, "LSRL", lambda t, u, v: (v, u, -_H + 0 * t, t)),
    (_lp_rm_sm_rm, True, "RSRL", lambda t, u, v: (v, u, -_H + 0 * t, t)),
    (_lp_rm_s_lm_rp, False, "LRSLR", lambda t, u, v: (t, -_H + 0 * t, u, -_H + 0 * t, v)),
)
_FLIP = str.maketrans("LR", "RL")
# The words: kinds (padded to 5 with "") per candidate row of ``candidates``.
WORDS: tuple[str, ...] = tuple(k if not rf else k.translate(_FLIP)
                               for _, _, k, _ in _BASE for rf in (False, False, True, True))


def candidates(x: _Arr, y: _Arr, phi: _Arr) -> tuple[_Arr, _Arr]:
    """Every word for normalised goal poses (x, y, phi) in the start frame (arrays of shape (N,)).

    Returns (lengths (W, N): total normalised length, inf where the word does not apply;
    segments (W, N, 5): signed normalised segment lengths, kinds in ``WORDS``; 0 pads).
    """
    x, y, phi = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (x, y, phi))
    xb = x * np.cos(phi) + y * np.sin(phi)
    yb = x * np.sin(phi) - y * np.cos(phi)
    segs = np.zeros((len(WORDS), x.size, 5))
    valid = np.zeros((len(WORDS), x.size), dtype=bool)
    row = 0
    for formula, backwards, _, lens in _BASE:
        px, py = (xb, yb) if backwards else (x, y)
        for tf, rf in ((1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)):  # time-flip, reflection
            t, u, v, ok = formula(tf * px, rf * py, tf * rf * phi)
            parts = lens(t, u, v)
            segs[row, :, :len(parts)] = np.stack(parts, axis=-1) * tf
            valid[row] = ok
            row += 1
    lengths = np.where(valid, np.abs(segs).sum(axis=-1), np.inf)
    return lengths, segs


# Scalar twins of the formulas above (math instead of numpy: ~50x faster for one pair, as the goal shot needs);
# ``tests/test_planning_reeds_shepp.py`` checks they give the same words as ``candidates``.
def _m2p(a: float) -> float:
    v = math.fmod(a, 2.0 * _PI)
    return v + 2.0 * _PI if v < -_PI else v - 2.0 * _PI if v > _PI else v


def _tau_omega_s(u: float, v: float, xi: float, eta: float, phi: float) -> tuple[float, float]:
    delta = _m2p(u - v)
    a = math.sin(u) - math.sin(delta)
    b = math.cos(u) - math.cos(delta) - 1.0
    t1 = math.atan2(eta * a - xi * b, xi * a + eta * b)
    t2 = 2.0 * (math.cos(delta) - math.cos(v) - math.cos(u)) + 3.0
    tau = _m2p(t1 + _PI) if t2 < 0.0 else _m2p(t1)
    return tau, _m2p(tau - u + v - phi)


_T3 = tuple[float, float, float] | None


def _s_lsl(x: float, y: float, phi: float, sp: float, cp: float) -> _T3:
    xi, eta = x - sp, y - 1.0 + cp
    u, t = math.hypot(xi, eta), math.atan2(eta, xi)
    v = _m2p(phi - t)
    return (t, u, v) if t >= -_ZERO and v >= -_ZERO else None


def _s_lsr(x: float, y: float, phi: float, sp: float, cp: float) -> _T3:
    xi, eta = x + sp, y - 1.0 - cp
    u1 = xi * xi + eta * eta
    if u1 < 4.0:
        return None
    u = math.sqrt(u1 - 4.0)
    t = _m2p(math.atan2(eta, xi) + math.atan2(2.0, u))
    v = _m2p(t - phi)
    return (t, u, v) if t >= -_ZERO and v >= -_ZERO else None


def _s_lrl(x: float, y: float, phi: float, sp: float, cp: float) -> _T3:
    xi, eta = x - sp, y - 1.0 + cp
    u1 = math.hypot(xi, eta)
    if u1 > 4.0:
        return None
    u = -2.0 * math.asin(0.25 * u1)
    t = _m2p(math.atan2(eta, xi) + 0.5 * u + _PI)
    v = _m2p(phi - t + u)
    return (t, u, v) if t >= -_ZERO and u <= _ZERO else None


def _s_lrlr_a(x: float, y: float, phi: float, sp: float, cp: float) -> _T3:
    xi, eta = x + sp, y - 1.0 - cp
    rho = 0.25 * (2.0 + math.hypot(xi, eta))
    if rho > 1.0:
        return None
    u = math.acos(rho)
    t, v = _tau_omega_s(u, -u, xi, eta, phi)
    return (t, u, v) if t >= -_ZERO and v <= _ZERO else None


def _s_lrlr_b(x: float, y: float, phi: float, sp: float, cp: float) -> _T3:
    xi, eta = x + sp, y - 1.0 - cp
    rho = (20.0 - xi * xi - eta * eta) / 16.0
    if not 0.0 <= rho <= 1.0:
        return None
    u = -math.acos(rho)
    if u < -_HALF_PI:
        return None
    t, v = _tau_omega_s(u, u, xi, eta, phi)
    return (t, u, v) if t >= -_ZERO and v >= -_ZERO else None


def _s_lrsl(x: float, y: float, phi: float, sp: float, cp: float) -> _T3:
    xi, eta = x - sp, y - 1.0 + cp
    rho = math.hypot(xi, eta)
    if rho < 2.0:
        return None
    r = math.sqrt(rho * rho - 4.0)
    u = 2.0 - r
    t = _m2p(math.atan2(eta, xi) + math.atan2(r, -2.0))
    v = _m2p(phi - _HALF_PI - t)
    return (t, u, v) if t >= -_ZERO and u <= _ZERO and v <= _ZERO else None


def _s_lrsr(x: float, y: float, phi: float, sp: float, cp: float) -> _T3:
    xi, eta = x + sp, y - 1.0 - cp
    rho = math.hypot(xi, eta)
    if rho < 2.0:
        return None
    t, u = math.atan2(xi, -eta), 2.0 - rho
    v = _m2p(t + _HALF_PI - phi)
    return (t, u, v) if t >= -_ZERO and u <= _ZERO and v <= _ZERO else None


def _s_lrslr(x: float, y: float, phi: float, sp: float, cp: float) -> _T3:
    xi, eta = x + sp, y - 1.0 - cp
    rho = math.hypot(xi, eta)
    if rho < 2.0:
        return None
    u = 4.0 - math.sqrt(rho * rho - 4.0)
    if u > _ZERO:
        return None
    t = _m2p(math.atan2((4.0 - u) * xi - 2.0 * eta, -2.0 * xi + (u - 4.0) * eta))
    v = _m2p(t - phi)
    return (t, u, v) if t >= -_ZERO and v >= -_ZERO else None


_SCALAR = (_s_lsl, _s_lsr, _s_lrl, _s_lrl, _s_lrlr_a, _s_lrlr_b, _s_lrsl, _s_lrsr, _s_lrsl, _s_lrsr, _s_lrslr)


def scalar_candidates(x: float, y: float, phi: float) -> list[tuple[str, tuple[float, ...]]]:
    """The words of ``candidates`` for one normalised goal pose: (kinds, signed normalised lengths)."""
    cp, sp = math.cos(phi), math.sin(phi)
    xb = x * cp + y * sp
    yb = x * sp - y * cp
    # the four transforms' headings are +-phi exactly: their sines and cosines once, not in each of 44 formulas
    plus, minus = (phi, sp, cp), (-phi, math.sin(-phi), math.cos(-phi))
    out = []
    row = 0
    for formula, (_, backwards, _, lens) in zip(_SCALAR, _BASE, strict=True):
        px, py = (xb, yb) if backwards else (x, y)
        for tf, rf, (ph, s_, c_) in ((1.0, 1.0, plus), (-1.0, 1.0, minus), (1.0, -1.0, minus), (-1.0, -1.0, plus)):
            res = formula(tf * px, rf * py, ph, s_, c_)
            if res is not None:
                parts = lens(*res)  # Python floats; times tf = +-1 is exactly them or their negatives
                out.append((WORDS[row], parts if tf > 0.0 else tuple(-p for p in parts)))
            row += 1
    return out


def _normalised(start: _Arr, goal: _Arr, radius: float) -> tuple[_Arr, _Arr, _Arr]:
    """Goal poses (N, 3) in the frames of start poses (N, 3), in units of the turning radius."""
    dx, dy = goal[:, 0] - start[:, 0], goal[:, 1] - start[:, 1]
    c, s = np.cos(start[:, 2]), np.sin(start[:, 2])
    return (c * dx + s * dy) / radius, (-s * dx + c * dy) / radius, _mod2pi(goal[:, 2] - start[:, 2])


def shortest_lengths(start: _Arr, goal: _Arr, radius: float) -> _Arr:
    """Shortest Reeds-Shepp length [m] for each pair of rear-axle poses (N, 3) -> (N,)."""
    start, goal = np.atleast_2d(start), np.atleast_2d(goal)
    lengths, _ = candidates(*_normalised(start, goal, radius))
    return radius * lengths.min(axis=0)


@dataclass(frozen=True)
class RSPath:
    """Segments as (kind, signed length in metres): kind 'L', 'R' or 'S'; negative length = reverse."""

    segments: tuple[tuple[str, float], ...]

    @property
    def length(self) -> float:
        """Total path length [m]."""
        return sum(abs(s) for _, s in self.segments)

    @property
    def cusps(self) -> int:
        """Changes of gear along the path."""
        return sum(1 for a, b in zip(self.segments, self.segments[1:], strict=False) if (a[1] < 0) != (b[1] < 0))


def shortest_paths(start: tuple[float, float, float], goal: tuple[float, float, float],
                   radius: float) -> list[RSPath]:
    """Reeds-Shepp candidates from ``start`` to ``goal`` (rear-axle poses), shortest first, each verified to end
    at the goal (to 1e-6) by ``sample``."""
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    c, s = math.cos(start[2]), math.sin(start[2])
    x, y, phi = (c * dx + s * dy) / radius, (-s * dx + c * dy) / radius, _m2p(goal[2] - start[2])
    paths = []
    for kinds, lens in scalar_candidates(x, y, phi):
        parts = tuple((k, radius * v) for k, v in zip(kinds, lens, strict=False) if abs(v) > 1e-9)
        if not parts:
            continue
        path = RSPath(parts)
        end = end_pose(start, path, radius)
        if math.hypot(end[0] - goal[0], end[1] - goal[1]) < 1e-6 and abs(_wrap(end[2] - goal[2])) < 1e-6:
            paths.append(path)
    paths.sort(key=lambda p: p.length)
    return paths


def shortest_length(start: tuple[float, float, float], goal: tuple[float, float, float], radius: float) -> float:
    """Shortest Reeds-Shepp length [m] of one pair (scalar; ``shortest_lengths`` for arrays)."""
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    c, s = math.cos(start[2]), math.sin(start[2])
    x, y, phi = (c * dx + s * dy) / radius, (-s * dx + c * dy) / radius, _m2p(goal[2] - start[2])
    return radius * min(sum(abs(v) for v in lens) for _, lens in scalar_candidates(x, y, phi))


def end_pose(start: tuple[float, float, float], path: RSPath, radius: float) -> tuple[float, float, float]:
    """Where ``path`` ends (closed form per segment)."""
    x, y, yaw = start
    for kind, length in path.segments:
        if kind == "S":
            x, y = x + length * math.cos(yaw), y + length * math.sin(yaw)
        else:
            k = 1.0 if kind == "L" else -1.0
            th = yaw + k * length / radius
            x += radius * k * (math.sin(th) - math.sin(yaw))
            y -= radius * k * (math.cos(th) - math.cos(yaw))
            yaw = th
    return x, y, yaw


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def sample(start: tuple[float, float, float], path: RSPath, radius: float, step: float | None) -> _Arr:
    """Poses (n, 4) = x, y, yaw, reverse (0/1) along ``path`` every ``step`` metres and at segment ends
    (``step=None``: segment ends only); the first row is the start, its gear that of the first segment."""
    x, y, yaw = start
    rows = [np.array([[x, y, yaw, float(path.segments[0][1] < 0) if path.segments else 0.0]])]
    for kind, length in path.segments:
        if length == 0.0:
            continue
        n = max(1, math.ceil(abs(length) / step)) if step else 1
        ds = np.arange(1, n + 1) * (length / n)
        if kind == "S":
            xs, ys, th = x + ds * math.cos(yaw), y + ds * math.sin(yaw), np.full(n, yaw)
        else:
            k = 1.0 if kind == "L" else -1.0
            th = yaw + k * ds / radius
            xs = x + radius * k * (np.sin(th) - math.sin(yaw))
            ys = y - radius * k * (np.cos(th) - math.cos(yaw))
        rows.append(np.stack([xs, ys, th, np.full(n, float(length < 0))], axis=1))
        x, y, yaw = float(xs[-1]), float(ys[-1]), float(th[-1])
    return np.concatenate(rows)


def sample_batch(start: tuple[float, float, float], paths: list[RSPath], radius: float,
                 step: float) -> tuple[_Arr, _Arr]:
    """The poses (x, y, yaw) of several paths from one ``start``, as ``sample(start, path, radius, step)`` gives
    them less the start row, in one numpy pass (the goal shot checks four candidates at once; per path,
    ``sample`` costs ~10 numpy calls a segment). Returns the poses (M, 3) and each path's first row in them.

    Segment ends are chained in scalar ``math`` where ``sample`` takes them from its numpy arrays, so the poses
    agree with ``sample``'s to round-off (1e-12 m, ``tests/test_planning_reeds_shepp.py``), not bit for bit.
    """
    rows: list[tuple[float, float, float, float, float]] = []  # per segment: start x, y, yaw, turn sign, step
    ns: list[int] = []
    firsts = []
    total = 0
    for path in paths:
        firsts.append(total)
        x, y, yaw = start
        for kind, length in path.segments:
            if length == 0.0:
                continue
            n = max(1, math.ceil(abs(length) / step))
            k = 0.0 if kind == "S" else (1.0 if kind == "L" else -1.0)
            d = length / n
            rows.append((x, y, yaw, k, d))
            ns.append(n)
            total += n
            end = n * d  # sample's last ds
            if k == 0.0:
                x, y = x + end * math.cos(yaw), y + end * math.sin(yaw)
            else:
                th = yaw + k * end / radius
                x, y, yaw = (x + radius * k * (math.sin(th) - math.sin(yaw)),
                             y - radius * k * (math.cos(th) - math.cos(yaw)), th)
    if not total:
        return np.empty((0, 3)), np.array(firsts, dtype=np.intp)
    n_arr = np.array(ns)
    per = np.repeat(np.array(rows), n_arr, axis=0)  # (total, 5): each sample's segment
    x0, y0, yaw0, k, d = per.T
    local = np.arange(1, total + 1) - np.repeat(np.cumsum(n_arr) - n_arr, n_arr)
    ds = local * d
    arc = k != 0.0
    th = np.where(arc, yaw0 + k * ds / radius, yaw0)
    rk = radius * k
    xs = np.where(arc, x0 + rk * (np.sin(th) - np.sin(yaw0)), x0 + ds * np.cos(yaw0))
    ys = np.where(arc, y0 - rk * (np.cos(th) - np.cos(yaw0)), y0 + ds * np.sin(yaw0))
    return np.stack([xs, ys, th], axis=1), np.array(firsts, dtype=np.intp)


def integrate(start: tuple[float, float, float], path: RSPath, radius: float,
              step: float | None = None) -> list[tuple[float, float, float, bool]]:
    """Poses (x, y, yaw, reverse) along ``path`` every ``step`` metres (and at segment ends), as tuples."""
    return [(float(a), float(b), float(c), bool(d)) for a, b, c, d in sample(start, path, radius, step)]
