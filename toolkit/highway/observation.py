"""The kinematic observation of §3.1.2: presence, x, y, vx, vy of the ego and its nearest vehicles."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from toolkit.highway.config import HighwayConfig
from toolkit.highway.simulation import EGO_ID, LoopGeometry, fast


@dataclass
class TrafficState:
    """Every vehicle in road coordinates: s along the loop, d left of the rightmost lane's centre."""

    ids: list[str]
    s: np.ndarray
    d: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    lane: np.ndarray

    @property
    def ego(self) -> int:
        return self.ids.index(EGO_ID)

    def index(self, vehicle_id: str) -> int:
        return self.ids.index(vehicle_id)


def read_traffic(geometry: LoopGeometry, lane_width: float) -> TrafficState:
    """Read all vehicles with plain getters (faster than subscriptions in libsumo, see the SUMO notes)."""
    ids = list(fast.vehicle_getIDList())
    offsets = geometry.offsets
    road, pos, lane_of, lat = (
        fast.vehicle_getRoadID, fast.vehicle_getLanePosition, fast.vehicle_getLaneIndex,
        fast.vehicle_getLateralLanePosition,
    )
    lanes = [lane_of(v) for v in ids]
    lane = np.array(lanes, dtype=np.int64)
    s = np.array([offsets[road(v)] + pos(v) for v in ids])
    d = lane * lane_width + np.array([lat(v) for v in ids])
    vx = np.array([fast.vehicle_getSpeed(v) for v in ids])
    vy = np.array([fast.vehicle_getLateralSpeed(v) for v in ids])
    return TrafficState(ids=ids, s=s, d=d, vx=vx, vy=vy, lane=lane)


class KinematicObservation:
    """A V×5 matrix; row 0 is the ego (absolute), then the V−1 closest vehicles (relative, ascending).

    ``vehicle_id`` is the car the matrix is centred on: the ego by default, another learning-controlled car in
    the adversarial scene (ch. 5.1), which sees the ego as one of its nearest vehicles.
    """

    def __init__(self, config: HighwayConfig, vehicle_id: str = EGO_ID) -> None:
        self.vehicle_id = vehicle_id
        self.cfg = config.observation
        if self.cfg.features != ("presence", "x", "y", "vx", "vy"):
            raise ValueError("only the thesis's features (presence, x, y, vx, vy) are implemented")
        self.scale = np.array(
            [1.0, self.cfg.position_range, self.cfg.position_range, self.cfg.velocity_range,
             self.cfg.velocity_range]
        )

    @property
    def space(self) -> gym.spaces.Box:
        shape = (self.cfg.vehicles_count, len(self.cfg.features))
        return gym.spaces.Box(low=-1.0, high=1.0, shape=shape, dtype=np.float32)

    def observe(self, traffic: TrafficState, geometry: LoopGeometry) -> np.ndarray:
        e = traffic.index(self.vehicle_id)
        dx = geometry.wrap(traffic.s - traffic.s[e])
        dy = traffic.d - traffic.d[e]
        dist = np.hypot(dx, dy)
        dist[e] = np.inf
        order = np.argsort(dist, kind="stable")[: self.cfg.vehicles_count - 1]
        order = order[dist[order] <= self.cfg.perception_distance]
        rows = np.zeros((self.cfg.vehicles_count, 5))
        rows[0] = (1.0, traffic.s[e], traffic.d[e], traffic.vx[e], traffic.vy[e])
        k = len(order) + 1
        rows[1:k, 0] = 1.0
        rows[1:k, 1] = dx[order]
        rows[1:k, 2] = dy[order]
        rows[1:k, 3] = traffic.vx[order] - traffic.vx[e]
        rows[1:k, 4] = traffic.vy[order] - traffic.vy[e]
        rows /= self.scale
        if self.cfg.clip:
            np.clip(rows, -1.0, 1.0, out=rows)
        return rows.astype(np.float32)
