"""The stacked observation of Table 4.12 (and its optional inputs), written in place each decision.

Per frame: lidar (n rays) / range, then the tail, each value clipped to [-1, 1]. ``obs.mode="thesis"``: target -
ego (x, y) / lot size, velocity (x, y) / v_max, acceleration (x, y) / a_brake, yaw rate / max yaw rate, in the
world frame (7). ``obs.mode="ego_frame"``: the same vectors in the ego frame plus the slot's axis relative to
the ego heading as cos/sin (9; 180°-periodic for a symmetric slot). Optional per frame: ``obs.lot_pose`` (+4),
``obs.near_target_m`` (+2), ``obs.path_ahead`` (+3); once after the frames ``obs.assist_hold`` (+2). The frames
are stacked oldest first (``obs.n_stack``). See ``parking.config.ObservationConfig`` for why each input exists.

One frame is written per decision into a preallocated array (the env's hot path), so the class keeps the scales
and per-episode target as plain attributes rather than recomputing them.

Both parking envs observe through this class: ``parking.env`` (the CARLA lots) and ``parking.scenes`` (§4.1's
garage and obstacles, whose target axis is always 180°-periodic and which have no route), so a frame is written
in one place.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from parking.config import LidarConfig, ObservationConfig, VehicleConfig, max_yaw_rate
from parking.guidance import PathGuide
from parking.layouts import LayoutGeometry

ASSIST_HOLD_INPUTS = 2  # obs.assist_hold: held (0/1) and decisions held in a row / obs.assist_hold_scale


class ParkingObservation:
    """The env's observation: frame writer, frame stack and the assist-hold inputs (module docstring)."""

    def __init__(self, obs: ObservationConfig, lidar: LidarConfig, vehicle: VehicleConfig, decision_dt: float,
                 geometry: LayoutGeometry, symmetric_slot: bool, ahead_scale: float = 0.0) -> None:
        """The config sections rather than a whole env config, so that both envs' configs can build it.

        ``symmetric_slot``: the slot-axis features are 180°-periodic; ``ahead_scale``: obs.path_ahead's
        lookahead plus a cell [m] (unused without it)."""
        v = vehicle
        self._n_rays = lidar.n_rays
        self._ego_frame = obs.mode == "ego_frame"
        self._lot_pose = obs.lot_pose
        self._near_target = obs.near_target_m > 0
        self._path_ahead = obs.path_ahead
        self._symmetric = symmetric_slot  # 180°-periodic slot-axis features
        per_frame = (self._n_rays + (9 if self._ego_frame else 7) + (4 if self._lot_pose else 0)
                     + (2 if self._near_target else 0) + (3 if self._path_ahead else 0))
        self.frames = np.zeros((obs.n_stack, per_frame), dtype=np.float32)
        self._hold_scale = obs.assist_hold_scale if obs.assist_hold else 0  # 0: not observed
        n_obs = obs.n_stack * per_frame + (ASSIST_HOLD_INPUTS if self._hold_scale else 0)
        self.space = spaces.Box(-1.0, 1.0, shape=(n_obs,), dtype=np.float32)

        self._pos_scale = max(geometry.width_m, geometry.height_m)
        self._v_scale = max(v.max_speed_mps, v.max_reverse_speed_mps)
        self._a_scale = v.max_brake_mps2
        self._w_scale = max_yaw_rate(v)
        self._inv_range = 1.0 / lidar.range_m
        self._lot_half = (0.5 * geometry.width_m, 0.5 * geometry.height_m)  # obs.lot_pose
        self._near_gain = self._pos_scale / obs.near_target_m if self._near_target else 0.0
        self._ahead_scale = ahead_scale  # obs.path_ahead
        self._decision_dt = decision_dt
        self._tx = self._ty = self._tyaw = 0.0
        self._guide: PathGuide | None = None
        self._vx_prev = self._vy_prev = 0.0

    def reset(self, target: tuple[float, float, float], guide: PathGuide | None, lidar: np.ndarray, x: float,
              y: float, yaw: float, velocity: tuple[float, float], yaw_rate: float) -> None:
        """Start an episode: the target pose (x, y, yaw), its route, and every frame the first one (no acceleration)."""
        self._tx, self._ty, self._tyaw = target
        self._guide = guide
        vx, vy = velocity
        self._vx_prev, self._vy_prev = vx, vy
        self.write_frame(self.frames[-1], lidar, x, y, yaw, vx, vy, 0.0, 0.0, yaw_rate)
        self.frames[:-1] = self.frames[-1]

    def push(self, lidar: np.ndarray, x: float, y: float, yaw: float, velocity: tuple[float, float],
             yaw_rate: float) -> None:
        """Drop the oldest frame and write this decision's, with the acceleration over the decision."""
        vx, vy = velocity
        ax = (vx - self._vx_prev) / self._decision_dt
        ay = (vy - self._vy_prev) / self._decision_dt
        self._vx_prev, self._vy_prev = vx, vy
        fr = self.frames
        fr[:-1] = fr[1:]
        self.write_frame(fr[-1], lidar, x, y, yaw, vx, vy, ax, ay, yaw_rate)

    def observe(self, held: int) -> np.ndarray:
        """The stacked frames, then (obs.assist_hold) whether the assist held the last decision, and how long."""
        obs = self.frames.flatten()
        if not self._hold_scale:
            return obs
        return np.append(obs, np.float32((held > 0, min(held / self._hold_scale, 1.0))))

    def write_frame(self, row: np.ndarray, lidar: np.ndarray, x: float, y: float, yaw: float, vx: float,
                    vy: float, ax: float, ay: float, w: float) -> None:
        """Fill one frame (module docstring) in place; every value clipped to [-1, 1]."""
        dx, dy = self._tx - x, self._ty - y
        ps, vs, acs = self._pos_scale, self._v_scale, self._a_scale
        if self._ego_frame:
            c, s = math.cos(yaw), math.sin(yaw)
            rel = self._tyaw - yaw
            k = 2.0 if self._symmetric else 1.0  # symmetric slot: 180°-periodic features
            tail: tuple[float, ...] = (
                (c * dx + s * dy) / ps, (-s * dx + c * dy) / ps, math.cos(k * rel), math.sin(k * rel),
                (c * vx + s * vy) / vs, (-s * vx + c * vy) / vs, (c * ax + s * ay) / acs, (-s * ax + c * ay) / acs,
                w / self._w_scale,
            )
        else:
            tail = (dx / ps, dy / ps, vx / vs, vy / vs, ax / acs, ay / acs, w / self._w_scale)
        if self._lot_pose:
            hw, hh = self._lot_half
            tail += ((x - hw) / hw, (y - hh) / hh, math.cos(yaw), math.sin(yaw))
        if self._near_target:
            tail += (tail[0] * self._near_gain, tail[1] * self._near_gain)
        if self._path_ahead:
            assert self._guide is not None  # built by the env whenever obs.path_ahead is on
            length, px, py = self._guide.query(x, y)
            px, py = (px - x) / self._ahead_scale, (py - y) / self._ahead_scale
            if self._ego_frame:
                c, s = math.cos(yaw), math.sin(yaw)
                px, py = c * px + s * py, -s * px + c * py
            tail += (px, py, length / ps)
        n = self._n_rays
        np.multiply(lidar, self._inv_range, out=row[:n], casting="unsafe")  # lidar is within [0, range]
        row[n:] = [-1.0 if v < -1.0 else (1.0 if v > 1.0 else v) for v in tail]
