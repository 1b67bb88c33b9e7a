"""Automatic emergency braking of a parking assistant (not in the thesis; ``ParkingEnvConfig.assist``).

Parking assistants with automatic braking stop the car before it touches an obstacle in its path. Here
the check is made once per decision, when the command is fixed for the decision's ticks: the bicycle model
(``ParkingSim.predict``) rolls the command out over the decision and then under full braking to rest, and
if the ego's outline, grown by a margin, would touch an obstacle at any of those poses, the decision is
turned into a full stop. Obstacles the grown outline already touches (the ego beside a car in a slot) count
only when the motion brings the ego nearer to them, so an assisted car can always drive away. With
``assist.steer_fallback`` the env first tries the same pedals and gear with other steering
(``STEER_FALLBACKS``, the nearest first) and brakes only if none passes the check, on the last decision's
steering, whose braking to rest was checked.

The distance test is the separating-axis gap of two convex polygons, vectorised over poses and obstacles:
the largest separation of their projections on the four edge normals of either box. It never exceeds the
true distance (it equals it unless the nearest features are two corners), so the assist errs on the side
of braking.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

# Steering (fractions of full lock) ``assist.steer_fallback`` tries before braking: full lock, half lock and
# straight ahead either way, a coarse grid because each costs a prediction and a gap check.
STEER_FALLBACKS = (-1.0, -0.5, 0.0, 0.5, 1.0)
_NEARER_TOL_M = 0.005  # gaps that shrink by less than this (numerical noise of a parallel move) do not count


def _edge_normals(polygons: np.ndarray) -> np.ndarray:
    """Unit normals (N, E, 2) of the edges of convex polygons (N, E, 2)."""
    edges = np.roll(polygons, -1, axis=1) - polygons
    normals = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)
    return normals / np.linalg.norm(normals, axis=-1, keepdims=True)


class BrakeAssist:
    """Decides, from the predicted poses of a command, whether the decision must brake instead."""

    def __init__(self, length_m: float, width_m: float, margin_m: float) -> None:
        self.half = np.array([0.5 * length_m, 0.5 * width_m])
        self.margin = float(margin_m)
        self._corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=np.float64) * self.half
        self._half_diagonal = np.hypot(*self.half)
        self.set_obstacles(np.zeros((0, 4, 2)))

    def set_obstacles(self, polygons: np.ndarray) -> None:
        """The walls and parked cars (M, E, 2) of this episode, each a convex polygon."""
        self._obstacles = np.asarray(polygons, dtype=np.float64)
        self._normals = _edge_normals(self._obstacles)
        proj = np.einsum("mcd,med->mec", self._obstacles, self._normals)  # each on its own normals, per edge
        self._own = (proj.min(axis=-1), proj.max(axis=-1))

    def set_union(self, *assists: BrakeAssist) -> None:
        """The obstacles of several assists at once (each set with ``set_obstacles``), so that one gap
        computation checks them all: the two-car scene joins the lot's and A's outline so."""
        self._obstacles = np.concatenate([a._obstacles for a in assists])
        self._normals = np.concatenate([a._normals for a in assists])
        self._own = tuple(np.concatenate([a._own[i] for a in assists]) for i in (0, 1))

    def gaps(self, poses: np.ndarray, which: np.ndarray | None = None) -> np.ndarray:
        """Separating-axis gap (K, M) [m] between the ego at each pose (K, 3) and each obstacle (or those of
        ``which``); < 0 = overlap."""
        obstacles, normals, (lo, hi) = self._obstacles, self._normals, self._own
        if which is not None:
            obstacles, normals, lo, hi = obstacles[which], normals[which], lo[which], hi[which]
        k, (m, c, _), e = len(poses), obstacles.shape, normals.shape[1]
        cos, sin = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        axes = np.stack([cos, sin, -sin, cos], axis=-1).reshape(k, 2, 2)  # rows: the ego's length, width axes
        centre = poses[:, :2]
        corners = centre[:, None, :] + self._corners @ axes  # (K, 4, 2)
        # On the ego's axes: its interval is centre ± half extent; the obstacle's from its corners.
        ego_mid = np.einsum("kd,kad->ka", centre, axes)  # (K, 2)
        obs_on_ego = (obstacles.reshape(m * c, 2) @ axes.reshape(2 * k, 2).T).reshape(m, c, k, 2)
        gap_ego = np.maximum(obs_on_ego.min(axis=1) - (ego_mid + self.half),
                             (ego_mid - self.half) - obs_on_ego.max(axis=1))
        # On the obstacle's edge normals.
        ego_on_obs = (corners.reshape(4 * k, 2) @ normals.reshape(m * e, 2).T).reshape(k, 4, m, e)
        gap_obs = np.maximum(ego_on_obs.min(axis=1) - hi, lo - ego_on_obs.max(axis=1))  # (K, M, E)
        return np.maximum(gap_ego.max(axis=-1).T, gap_obs.max(axis=-1))

    def must_brake(self, current: tuple[float, float, float], predicted: np.ndarray) -> bool:
        """Whether the predicted poses bring the grown outline onto an obstacle (see the module docstring)."""
        return self.must_brake_each(current, (predicted,))[0]

    def must_brake_each(self, current: tuple[float, float, float], predictions: Sequence[np.ndarray]) -> list[bool]:
        """``must_brake`` for each of several commands' predicted poses from the same pose, in one gap
        computation (the steering fallback checks its candidates so)."""
        verdicts = [False] * len(predictions)
        if not len(self._obstacles):
            return verdicts
        # Only obstacles within reach of a circle round every pose (its centre here, its radius the travel plus
        # the ego's half diagonal) on one of their own edge normals can be within the margin.
        here = np.asarray(current[:2])
        along = self._normals @ here  # (M, E)
        lo, hi = self._own
        distance = np.maximum(along - hi, lo - along).max(axis=1)
        nears = []
        for predicted in predictions:
            if not len(predicted):
                nears.append(np.zeros(0, dtype=np.intp))
                continue
            reach = np.sqrt(((predicted[:, :2] - here) ** 2).sum(axis=1).max()) + self._half_diagonal + self.margin
            nears.append(np.flatnonzero(distance < reach))
        checked = [i for i, near in enumerate(nears) if len(near)]
        if not checked:
            return verdicts
        union = np.unique(np.concatenate([nears[i] for i in checked]))
        gaps = self.gaps(np.vstack([np.asarray(current, dtype=np.float64)[None],
                                    *(predictions[i] for i in checked)]), union)
        now_all, row = gaps[0], 1
        for i in checked:
            cols = np.searchsorted(union, nears[i])  # this command's own obstacles within reach
            rows = gaps[row:row + len(predictions[i]), cols]
            row += len(predictions[i])
            now, ahead = now_all[cols], rows.min(axis=0)
            close = ahead < self.margin
            already = now < self.margin
            verdicts[i] = bool(np.any(close & (~already | (ahead < now - _NEARER_TOL_M))))
        return verdicts


class _Assist(Protocol):
    def must_brake(self, current: tuple[float, float, float], predicted: np.ndarray) -> bool: ...

    def must_brake_each(self, current: tuple[float, float, float], predictions: Sequence[np.ndarray]
                        ) -> list[bool]: ...


class _Predictor(Protocol):
    @property
    def pose(self) -> tuple[float, float, float]: ...

    def predict(self, throttle: float, steer: float, brake: float, reverse: bool, ticks: int) -> np.ndarray: ...

    def predict_each(self, throttle: float, steers: Sequence[float], brake: float, reverse: bool,
                     ticks: int) -> list[np.ndarray]: ...


def safe_steer(assist: _Assist, sim: _Predictor, throttle: float, steer: float, brake: float, reverse: bool,
               ticks: int) -> float | None:
    """The steering of ``STEER_FALLBACKS`` nearest to ``steer`` that the assist lets through, if any (all the
    candidates checked at once: most fail, so a one-by-one check would have made most of the calls anyway)."""
    candidates = [c for c in sorted(STEER_FALLBACKS, key=lambda c: abs(c - steer)) if c != steer]
    pose = sim.pose
    blocked = assist.must_brake_each(pose, sim.predict_each(throttle, candidates, brake, reverse, ticks))
    return next((c for c, b in zip(candidates, blocked, strict=True) if not b), None)


def assist_decision(assist: _Assist, sim: _Predictor, throttle: float, steer: float, brake: float, reverse: bool,
                    ticks: int, steer_fallback: bool, last_steer: float | None
                    ) -> tuple[float, float, float, bool, bool]:
    """The command the assisted car drives for one decision: (throttle, steer, brake, braked, steered).

    Passed through if its motion keeps clear; else (``steer_fallback``) the nearest safe steering; else a full
    stop, on the last decision's steering where the fallback is on (that decision's braking to rest was checked
    on its own arc, a new steering's was not). ``assist`` and ``sim`` are taken per call, not held, since the
    adversarial scene swaps the env's for two-car ones after construction.
    """
    if not assist.must_brake(sim.pose, sim.predict(throttle, steer, brake, reverse, ticks)):
        return throttle, steer, brake, False, False
    safe = safe_steer(assist, sim, throttle, steer, brake, reverse, ticks) if steer_fallback else None
    if safe is not None:
        return throttle, safe, brake, False, True
    if steer_fallback and last_steer is not None:
        steer = last_steer
    return 0.0, steer, 1.0, True, False
