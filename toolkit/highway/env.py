"""The highway tactical decision-making environment of thesis ch. 3, on SUMO through libsumo."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import libsumo
import numpy as np

from toolkit.highway.config import HighwayConfig
from toolkit.highway.maneuvers import BehaviorExecutor, action_names
from toolkit.highway.observation import KinematicObservation, TrafficState, read_traffic
from toolkit.highway.rewards import HighwayReward
from toolkit.highway.simulation import EGO_ID, EGO_TYPE, NPV_TYPE, HighwaySimulation, SimulationError, fast
from toolkit.highway.traffic import Placement, draw_traffic
from toolkit.spaces import EpisodeOverError, check_action

LANE_WIDTH = 3.2  # sumo_nets/build_highway.py LANE_WIDTH_M


class HighwayEnv(gym.Env):
    """A 3-lane loop highway with IDM/LC2013 traffic; the agent decides maneuvers at 1 Hz.

    ``config`` is a :class:`HighwayConfig` or a dict of its fields; keyword overrides (e.g.
    ``style="aggressive"``, ``actions="low-level"``) are applied on top.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(
        self,
        config: HighwayConfig | dict[str, Any] | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        if config is None:
            config = HighwayConfig()
        elif isinstance(config, dict):
            config = HighwayConfig.from_dict(config)
        if overrides:
            config = config.with_updates(**overrides)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        self.sim = HighwaySimulation(config)
        self.executor = BehaviorExecutor(config)
        self.observer = KinematicObservation(config)
        self.reward_fn = HighwayReward(config)
        self.action_labels = action_names(config.actions)
        self.action_space = gym.spaces.Discrete(len(self.action_labels))
        self.observation_space = self.observer.space
        if not config.observation.clip:
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, self.observation_space.shape, np.float32)
        self.traffic: TrafficState | None = None
        self._renderer = None

    # --- gymnasium API ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(2**31 - 1))
        self.sim.start(episode_seed)
        geometry = self.sim.geometry
        assert geometry is not None
        rng = np.random.default_rng(episode_seed)
        ego, npvs = draw_traffic(self.config, rng, geometry.length)
        ego, npvs, ego_speed = self._scenario(options or {}, ego, npvs, geometry.length)
        speeds = self.config.traffic.lane_speeds
        keep_right = str(self.config.traffic.npv_keep_right)
        self.sim.add_vehicle(EGO_ID, EGO_TYPE, ego.s, ego.lane, ego_speed)
        for k, npv in enumerate(npvs):
            vid = f"npv{k}"
            # SUMO applies a speed factor only after insertion, so insert at most at the lane's limit.
            limit = speeds[npv.lane]
            self.sim.add_vehicle(vid, NPV_TYPE, npv.s, npv.lane, limit * min(npv.speed_factor, 1.0))
            libsumo.vehicle.setSpeedFactor(vid, npv.speed_factor)
            libsumo.vehicle.setParameter(vid, "laneChangeModel.lcKeepRight", keep_right)
        self.sim.step()  # inserts everyone at t = 0
        self.executor.reset(ego_speed)
        self.speed = libsumo.vehicle.getSpeed(EGO_ID)
        self.lane = libsumo.vehicle.getLaneIndex(EGO_ID)
        warmup = 0 if "npvs" in (options or {}) else round(self.config.traffic.warmup / self.config.step_length)
        for _ in range(warmup):  # random traffic only: a scripted scenario starts exactly as placed
            self.executor.apply(0.0, self.speed, self.lane)  # keep lane (ACC) while the insertion braking settles
            self.sim.step()
            self.speed, self.lane = fast.vehicle_getSpeed(EGO_ID), fast.vehicle_getLaneIndex(EGO_ID)
        self._sim_steps = 0  # counted, not summed, so 300 steps of 0.2 s end at exactly 60.0 s
        self.time = 0.0
        self.decisions = 0
        self.previous_action: int | None = None
        self._episode_over = False
        self.traffic = read_traffic(geometry, LANE_WIDTH)
        obs = self.observer.observe(self.traffic, geometry)
        info = {"seed": episode_seed, "npv_count": len(npvs), "lane_index": self.lane, "speed": self.speed}
        return obs, info

    def step(self, action):
        if self.traffic is None:
            raise RuntimeError("call reset() before step()")
        if self._episode_over:
            raise EpisodeOverError()
        action = check_action(self.action_space, action)
        cfg = self.config
        dt = cfg.step_length
        self.executor.set_action(action, self.time)
        speeds: list[float] = []
        lanes: list[int] = []
        collided = False
        apply, step = self.executor.apply, self.sim.step
        get_speed, get_lane = fast.vehicle_getSpeed, fast.vehicle_getLaneIndex
        colliding = fast.simulation_getCollidingVehiclesIDList
        speed, lane = self.speed, self.lane
        for _ in range(cfg.substeps):
            apply(self._sim_steps * dt, speed, lane)
            step()
            self._sim_steps += 1
            try:
                speed = get_speed(EGO_ID)
                lane = get_lane(EGO_ID)
            except libsumo.TraCIException as exc:
                raise SimulationError(f"the ego left the simulation at t={self.time:.1f}s: {exc}") from exc
            speeds.append(speed)
            lanes.append(lane)
            if EGO_ID in colliding():
                collided = True
                break
        previous_speed, previous_lane = self.speed, self.lane
        self.speed, self.lane = speed, lane
        self.time = self._sim_steps * dt
        accels = tuple((v1 - v0) / dt for v0, v1 in zip((previous_speed, *speeds[:-1]), speeds, strict=True))
        changes = np.diff([previous_lane, *lanes])
        left, right = int(changes[changes > 0].sum()), int(-changes[changes < 0].sum())
        n = len(speeds)
        components = {
            "collision": -1.0 if collided else 0.0,
            "right_lane": sum(map(self.reward_fn.right_lane, lanes)) / n,
            "high_speed": sum(map(self.reward_fn.high_speed, speeds)) / n,
        }
        reward = self.reward_fn.total(components)
        self.decisions += 1
        geometry = self.sim.geometry
        assert geometry is not None
        self.traffic = read_traffic(geometry, LANE_WIDTH)
        obs = self.observer.observe(self.traffic, geometry)
        terminated = collided
        truncated = not terminated and self.decisions >= cfg.max_decisions
        info = {
            "time": self.time,
            "speed": self.speed,
            "speeds": tuple(speeds),
            "accelerations": accels,
            "lane_index": self.lane,
            "lane_changes_left": left,
            "lane_changes_right": right,
            "maneuver": action,
            "maneuver_name": self.action_labels[action],
            "decision_changed": self.previous_action is not None and action != self.previous_action,
            "distance": dt * sum(speeds),
            "collision": collided,
            "collided_with": _collision_partner() if collided else "",
            "reward_components": components,
        }
        self.previous_action = action
        self._episode_over = terminated or truncated
        return obs, float(reward), terminated, truncated, info

    def _scenario(
        self, options: dict[str, Any], ego: Placement, npvs: list[Placement], loop_length: float
    ) -> tuple[Placement, list[Placement], float]:
        """Apply ``reset(options=...)`` overrides: a scripted scenario for tests and stress tests.

        Keys: ``ego_s`` (loop coordinate [m]), ``ego_lane``, ``ego_speed`` [m/s], and ``npvs``, a list of
        ``{"offset": m ahead of the ego (negative: behind), "lane": i, "speed": desired m/s}`` replacing
        the random traffic.
        """
        unknown = set(options) - {"ego_s", "ego_lane", "ego_speed", "npvs"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; known: ego_s, ego_lane, ego_speed, npvs")
        lane = int(options.get("ego_lane", ego.lane))
        if not 0 <= lane < self.config.lanes:
            raise ValueError(f"ego_lane must be in [0, {self.config.lanes - 1}], got {lane}")
        ego = Placement(s=float(options.get("ego_s", ego.s)) % loop_length, lane=lane, speed_factor=1.0)
        speeds = self.config.traffic.lane_speeds
        if "npvs" in options:
            npvs = [
                Placement(
                    s=(ego.s + float(v["offset"])) % loop_length,
                    lane=int(v["lane"]),
                    speed_factor=float(v.get("speed", speeds[int(v["lane"])])) / speeds[int(v["lane"])],
                )
                for v in options["npvs"]
            ]
        default_speed = self.config.ego.initial_speed or speeds[ego.lane]
        return ego, npvs, float(options.get("ego_speed", default_speed))

    def render(self):
        if self.render_mode != "rgb_array" or self.traffic is None:
            return None
        if self._renderer is None:
            from toolkit.highway.render import BirdsEyeRenderer

            self._renderer = BirdsEyeRenderer(self.config, LANE_WIDTH)
        assert self.sim.geometry is not None
        return self._renderer.draw(self.traffic, self.sim.geometry, self.time)

    def close(self) -> None:
        self.sim.close()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _collision_partner() -> str:
    for c in libsumo.simulation.getCollisions():
        if EGO_ID in (c.collider, c.victim):
            return c.victim if c.collider == EGO_ID else c.collider
    return ""
