"""Gymnasium parking environments (thesis §4.2-4.3): perpendicular, skewed and parallel lots.

Action (Table 4.12): Box(-1, 1, (4,)) = (throttle, steering, brake, reverse). Throttle and brake pedal are
``max(a, 0)`` (a negative value is "pedal released", so a zero-mean policy neither floors nor locks the car),
steering is a fraction of ±30°, reverse gear is engaged while ``a[3] > 0``.

Observation (Table 4.12, ``obs.mode="thesis"``): per frame lidar (61) / range, target - ego (x, y) / size,
velocity (x, y) / v_max, acceleration (x, y) / a_brake, yaw rate / max yaw rate - world frame, 68 values;
5 frames stacked oldest first = 340 floats in [-1, 1]. ``obs.mode="ego_frame"`` replaces the world-frame
vectors by ego-frame ones and adds the slot's axis relative to the ego heading (70 per frame, 350 total).
``obs.lot_pose`` (either mode) appends the ego's pose in the lot: x, y about the centre / half size, cos/sin
of the heading (+4 per frame); ``obs.near_target_m`` > 0 appends the target offset x, y once more, in metres
over that size (+2 per frame: a fine-resolution copy for the last metres into the slot); ``obs.path_ahead``
appends the point a few metres ahead on the free-space path to the target (x, y) and the path's length (+3);
``obs.assist_hold`` appends, once after the frames, whether the brake assist held the last decision and for
how many in a row (+2).

Reward (Table 4.11), every component in ``info["reward_components"]`` each step: distance and heading in
[-0.1, 0] (dense), collision (-phase penalty on each decision with a contact), goal (15, or 0 on a misaligned
skewed arrival), alignment (10 -> 0 linearly over 0°-15°), and for parallel far_side (-1, terminal) and
forward_pass (dense, [0, 0.1], new progress forward past the target slot). With
``reward.charge_dense_after_failure`` a terminal collision or far-side exit also carries the crash step's
dense penalty for each remaining decision. ``reward.clearance_weight`` (not in the thesis, default 0) adds
clearance, a dense penalty in [-weight, 0] as the lidar's nearest hit comes within ``clearance_margin_m`` of
the ego's outline. ``assist.enabled`` (not in the thesis, default off) turns a decision whose motion would
bring the ego within ``assist.margin_m`` of an obstacle into a full stop (``parking.brake_assist``), charged
-``assist.brake_penalty`` as the reward component assist; with ``assist.steer_fallback`` it first tries the
nearest safe steering (``STEER_FALLBACKS``), charged alike.

Training only, not in the thesis: ``replay.failed_probability`` > 0 replays the seeds of failed episodes in
unseeded resets (``parking.replay``); the reset info says ``replayed``.

The env composes the pieces, as ``toolkit.highway`` does: ``parking.observation`` (frames), ``parking.rewards``
(the terms), ``parking.termination`` (the in-slot test and the reasons), ``parking.brake_assist`` (the assist's
decision), on ``parking.sim`` and ``parking.lidar``. :class:`EgoCarEnv` holds what it shares with §4.1's scenes
(``parking.scenes.SceneEnv``): the phase switch, the episode's counters, the physics ticks of one decision, the
episode summary and the renderer.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from parking.brake_assist import STEER_FALLBACKS, BrakeAssist, assist_decision
from parking.config import LidarConfig, ParkingEnvConfig, SimConfig, VehicleConfig, check_phase
from parking.errors import ParkingConfigError
from parking.geometry import wrap_angle
from parking.goal_window import GoalWindow
from parking.guidance import PathGuide
from parking.layouts import LAYOUTS, Scenario, adjacent_slots, build_geometry, npv_corners, sample_scenario
from parking.lidar import Lidar
from parking.observation import ASSIST_HOLD_INPUTS, ParkingObservation
from parking.render import render_frame
from parking.replay import FailedScenarioReplay
from parking.rewards import REWARD_COMPONENTS, ParkingReward, total
from parking.sim import ParkingSim
from parking.termination import TERMINATION_REASONS, Termination
from toolkit.spaces import EpisodeOverError, check_action

# The spawn, in the reset's and the final step's info: parked cars, start distance and clearance [m].
SCENARIO_KEYS: tuple[str, ...] = ("n_npvs", "start_distance_m", "start_clearance_m")
# What the first contact of an episode was with ("" if none): where the collisions come from.
COLLISION_OBJECTS: tuple[str, ...] = ("wall", "adjacent_car", "parked_car")
__all__ = ["ASSIST_HOLD_INPUTS", "COLLISION_OBJECTS", "REWARD_COMPONENTS", "SCENARIO_KEYS", "TERMINATION_REASONS",
           "STEER_FALLBACKS", "EgoCarEnv", "ParkingEnv"]


class EgoCarEnv(gym.Env):
    """What the CARLA lots' :class:`ParkingEnv` and §4.1's ``parking.scenes.SceneEnv`` share, kept in one place
    so that both drive, count and switch phases alike: the curriculum phase switch, the episode's counters, the
    physics ticks of one decision, the episode summary of the last step's info, and the renderer.

    A subclass calls ``_configure`` and ``_build_car``, sets ``_phase`` and ``_pending_phase`` and, each reset,
    ``_collision_terminal`` and ``_scenario_info``; it gives ``_arrival`` and ``_contacted_object``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}  # 5 Hz decisions (§4.2.2)

    # ------------------------------------------------------------------------------------------ construction
    def _configure(self, cfg: Any, extra: dict[str, Any], phase: int | None, observation_mode: str | None,
                   n_rays: int | None, render_mode: str | None) -> None:
        """Set ``config``: ``cfg`` with the constructor's shorthands (``phase``, ``observation_mode``, ``n_rays``)
        added to the dotted overrides ``extra``; and ``render_mode``, checked."""
        if phase is not None:
            extra["phase"] = phase
        if observation_mode is not None:
            extra["obs.mode"] = observation_mode
        if n_rays is not None:
            extra["lidar.n_rays"] = n_rays
        if extra:
            cfg = cfg.with_overrides(extra)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ParkingConfigError(f"unknown render_mode {render_mode!r}; valid options: rgb_array")
        self.config = cfg
        self.render_mode = render_mode

    def _build_car(self, vehicle: VehicleConfig, sim: SimConfig, lidar: LidarConfig, walls: np.ndarray) -> None:
        """The physics, the lidar and the decision's constants; ``_outline``: the distance from the lidar (the
        body's centre) to the ego's outline along each ray, which turns lidar ranges into clearances."""
        self.sim = ParkingSim(vehicle, sim, walls)
        self.lidar = Lidar(lidar.n_rays, lidar.range_m)
        ang = self.lidar.angles
        with np.errstate(divide="ignore"):
            self._outline = np.minimum(0.5 * vehicle.length_m / np.abs(np.cos(ang)),
                                       0.5 * vehicle.width_m / np.abs(np.sin(ang)))
        self._decision_dt = sim.decision_dt
        self._ticks = sim.decision_period

    def _clearance_in_range(self, lid: np.ndarray) -> float:
        """The nearest lidar hit beyond the ego's outline; the lidar range if no ray hits anything."""
        hit = lid < self.lidar.range_m
        return float((lid[hit] - self._outline[hit]).min()) if hit.any() else float(self.lidar.range_m)

    # ----------------------------------------------------------------------------------------------- phase
    @property
    def phase(self) -> int:
        """The curriculum phase (1-based) of the current episode."""
        return self._phase

    def set_phase(self, phase: int) -> None:
        """Switch the curriculum phase from the next ``reset()`` on (callable via ``VecEnv.env_method``)."""
        check_phase(phase, len(self.config.phases))
        self._pending_phase = int(phase)

    def get_phase(self) -> int:
        """The phase the next episode will use."""
        return self._pending_phase if self._pending_phase is not None else self._phase

    def _begin_phase(self) -> None:
        """At reset: the phase ``set_phase`` asked for becomes the episode's (never one episode under two)."""
        if self._pending_phase is not None:
            self._phase, self._pending_phase = self._pending_phase, None

    # ------------------------------------------------------------------------------------------- episode
    def _start_episode(self, x: float, y: float, yaw: float) -> np.ndarray:
        """Zero the episode's counters at the start pose (x, y, yaw) and scan it; returns the lidar."""
        self._steps = 0
        self._episode_over = False
        self._gear: bool | None = None
        self._gear_changes = 0
        self._assist_brakes = 0
        self._assist_steers = 0
        self._path = 0.0
        self._collision_steps = 0
        self._collision_object = ""
        self.trajectory = [(x, y, yaw, False)]
        lid = self.lidar.scan(x, y, yaw)
        self.last_lidar = lid
        self._min_lidar = float(lid.min())
        return lid

    def _arrival(self, x: float, y: float, yaw: float) -> tuple[bool, str | None]:
        """(in the target at this pose, the termination reason that ends the episode there or None)."""
        raise NotImplementedError

    def _contacted_object(self) -> str:
        """What the sim's last contact was with (the episode's ``collision_object``)."""
        raise NotImplementedError

    # ------------------------------------------------------------------------------------------ planning
    def planning_goal(self) -> GoalWindow:
        """The current episode's success window, for a planner (``parking.planning``; after ``reset``)."""
        raise NotImplementedError

    def drive_action(self, throttle: float, steer: float, brake: float, reverse: bool) -> np.ndarray:
        """An action of this env's space that commands ``throttle``, ``brake`` in [0, 1], ``steer`` in [-1, 1]
        (a fraction of full lock) in the forward or ``reverse`` gear: what a path follower sends, whatever the
        env's action layout."""
        raise NotImplementedError

    def _drive(self, throttle: float, steer: float, brake: float, reverse: bool, x: float, y: float
               ) -> tuple[bool, bool, str | None, float, float, float]:
        """Tick the physics for one decision from (x, y), stopping at a terminal contact or an arrival (checked
        every tick, so the car cannot pass through the target between decisions); count the decision, and it as a
        collision step if it had a contact.

        Returns (contact, in the target at some tick, termination reason or None, x, y, yaw)."""
        sim = self.sim
        tick, arrival = sim.tick, self._arrival
        yaw = 0.0
        contact = arrived = False
        reason: str | None = None
        for _ in range(self._ticks):
            hit = tick(throttle, steer, brake, reverse)
            xn, yn, yaw = sim.pose
            self._path += math.hypot(xn - x, yn - y)
            x, y = xn, yn
            if hit:
                contact = True
                if not self._collision_object:
                    self._collision_object = self._contacted_object()
                if self._collision_terminal:
                    reason = "collision"
                    break
            in_target, reason = arrival(x, y, yaw)
            if in_target:
                arrived = True
                if reason is not None:
                    break
        self._steps += 1
        if contact:
            self._collision_steps += 1
        return contact, arrived, reason, x, y, yaw

    def _episode_summary(self, reason: str, final: Mapping[str, float]) -> dict[str, Any]:
        """The last step's episode keys; ``final``: the final alignment error (where the target has an axis) and
        distance, in that order."""
        return {
            "success": reason == "success",
            "is_success": reason == "success",
            "collision": self._collision_steps > 0,
            "timeout": reason == "timeout",
            "termination_reason": reason,
            "episode_length": self._steps,
            "episode_length_s": self._steps * self._decision_dt,
            **final,
            "gear_changes": self._gear_changes,
            "assist_brakes": self._assist_brakes,
            "assist_steers": self._assist_steers,
            "path_length_m": self._path,
            "min_lidar_distance_m": self._min_lidar,
            "collision_steps": self._collision_steps,
            "collision_object": self._collision_object,
            **self._scenario_info,
        }

    # ------------------------------------------------------------------------------------------- rendering
    def render(self) -> np.ndarray | None:
        """Bird's-eye RGB frame (slots, target, NPVs, lidar rays, trajectory) when render_mode='rgb_array'."""
        if self.render_mode != "rgb_array":
            return None
        return render_frame(self)


class ParkingEnv(EgoCarEnv):
    """A parking lot with one ego car; see the module docstring for spaces and reward.

    Construct with a layout name and optionally a full :class:`ParkingEnvConfig`, a curriculum ``phase``
    (1-3; default 3 = evaluation conditions), the ``observation_mode``, ``n_rays``, or dotted ``overrides``
    such as ``{"reward.heading_symmetric": True}``.
    """

    def __init__(self, layout: str | None = None, config: ParkingEnvConfig | None = None,
                 phase: int | None = None, observation_mode: str | None = None, n_rays: int | None = None,
                 overrides: Mapping[str, Any] | None = None, render_mode: str | None = None) -> None:
        cfg = config if config is not None else ParkingEnvConfig(layout=layout or "perpendicular")
        if not isinstance(cfg, ParkingEnvConfig):
            raise ParkingConfigError(f"config must be a ParkingEnvConfig, got {type(cfg).__name__}")
        if layout is not None and layout != cfg.layout:
            if config is not None:  # e.g. gym.make("parking/Perpendicular-v0", config=<skewed config>)
                raise ParkingConfigError(f"layout {layout!r} conflicts with config.layout {cfg.layout!r}; "
                                         "make the env id of the config's layout or drop one of them")
            cfg = cfg.replace(layout=layout)
        self._configure(cfg, dict(overrides or {}), phase, observation_mode, n_rays, render_mode)
        cfg = self.config
        self.lot = LAYOUTS[cfg.layout]  # the config has checked the name
        self.geometry = build_geometry(cfg.layout)
        self.rules = cfg.layout_rules
        self._phase = cfg.phase
        self._pending_phase: int | None = None

        v = cfg.vehicle
        self._build_car(v, cfg.sim, cfg.lidar, self.geometry.walls)
        self.assist = BrakeAssist(v.length_m, v.width_m, cfg.assist.margin_m) if cfg.assist.enabled else None
        rp = cfg.replay
        self.replay = (FailedScenarioReplay(rp.failed_probability, rp.capacity, rp.max_plays)
                       if rp.failed_probability > 0 else None)
        rw = cfg.reward
        self.observer = ParkingObservation(cfg.obs, cfg.lidar, v, cfg.sim.decision_dt, self.geometry,
                                           self.rules.heading_symmetric_slot,
                                           rw.guidance_lookahead_m + rw.guidance_resolution_m)
        self.reward_fn = ParkingReward(cfg, self.geometry)
        self.termination = Termination(self.rules, v, cfg.sim.max_episode_steps)
        self.observation_space = self.observer.space
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self._uses_route = cfg.reward.guidance == "free_space_path" or cfg.obs.path_ahead
        self._steer_fallback = cfg.assist.steer_fallback

        self.scenario: Scenario | None = None
        self._steps = 0
        self.trajectory: list[tuple[float, float, float, bool]] = []
        self.last_lidar = np.full(cfg.lidar.n_rays, cfg.lidar.range_m)

    # ----------------------------------------------------------------------------------------------- reset
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode (§4.2.1 / §4.3.1 spawning).

        ``options`` (all optional, for scripted tests and evaluation): ``target_index``, ``n_npvs``,
        ``npv_slots`` (explicit list), ``ego_pose`` (x, y, yaw), ``ego_speed`` and ``target_reversed`` (the
        target's alignment turned by 180°: parked facing out of the slot; with ``rules.heading_symmetric_slot``
        both alignments count alike). With ``replay`` on, an unseeded reset may replay a failed episode's seed
        (``parking.replay``).
        """
        if self.replay is not None and not options:
            seed = self.replay.episode_seed(seed)
        super().reset(seed=seed)
        options = dict(options or {})
        self._begin_phase()
        cfg = self.config
        ph = cfg.phases[self._phase - 1]
        rng = self.np_random
        if "npv_slots" in options:
            n_npvs = 0
        elif "n_npvs" in options:
            n_npvs = int(options["n_npvs"])
        elif ph.npvs:
            lo, hi = ph.npv_range or self.rules.npv_range
            n_npvs = int(rng.integers(lo, hi + 1))
        else:
            n_npvs = 0
        sc = sample_scenario(cfg.layout, rng, n_npvs, cfg.vehicle, self.rules, cfg.sim.spawn_clearance_m,
                             options.get("target_index"), ph.max_start_distance_m)
        if "npv_slots" in options:
            slots = tuple(sorted(int(i) for i in options["npv_slots"]))
            if sc.target_index in slots:
                raise ParkingConfigError("npv_slots must not contain the target slot")
            sc = Scenario(sc.layout, sc.target_index, slots, sc.ego_pose, sc.spawn_side)
        if "ego_pose" in options:
            x, y, yaw = (float(c) for c in options["ego_pose"])
            side = sc.spawn_side
            if self.lot.two_sided:
                side = -1 if x < self.geometry.slots[sc.target_index].cx else 1
            sc = Scenario(sc.layout, sc.target_index, sc.npv_slots, (x, y, yaw), side)
        self.scenario = sc
        self._apply_phase_rules(ph)

        npvs = npv_corners(self.geometry, sc.npv_slots, cfg.vehicle)
        self.npv_polygons = npvs
        self.sim.set_npvs(npvs, keys=sc.npv_slots)
        obstacles = np.concatenate([self.geometry.walls, npvs], axis=0)
        self.lidar.set_polygons(obstacles)
        if self.assist is not None:
            self.assist.set_obstacles(obstacles)
        x, y, yaw = sc.ego_pose
        self.sim.place_ego(x, y, yaw, float(options.get("ego_speed", 0.0)))

        t = self.geometry.slots[sc.target_index]
        self.target = t
        self._tx, self._ty, self._tyaw = t.cx, t.cy, t.yaw
        if options.get("target_reversed"):
            self._tyaw = wrap_angle(t.yaw + math.pi)
        self.termination.set_target(t, self._tyaw)
        rw = cfg.reward
        self._guide = None
        if self._uses_route:
            g = self.geometry
            self._guide = PathGuide(npvs, g.width_m, g.height_m, (t.cx, t.cy), 0.5 * cfg.vehicle.width_m,
                                    rw.guidance_resolution_m, rw.guidance_lookahead_m,
                                    rw.guidance_narrow_weight, rw.guidance_narrow_margin_m)
        self.reward_fn.reset((self._tx, self._ty), self._guide, self._collision_penalty)

        lid = self._start_episode(x, y, yaw)
        self._last_steer: float | None = None  # the steering the last decision drove with
        self._held = 0  # consecutive braked decisions (obs.assist_hold)
        self.observer.reset((self._tx, self._ty, self._tyaw), self._guide, lid, x, y, yaw, self.sim.velocity,
                            self.sim.yaw_rate)
        # How hard the scenario is, for breaking evaluation results down (repeated in the final step's info).
        self._scenario_info = {"n_npvs": len(sc.npv_slots),
                               "start_distance_m": math.hypot(x - t.cx, y - t.cy),
                               "start_clearance_m": self._clearance_in_range(lid)}
        info = {"phase": self._phase, "target_index": sc.target_index, "spawn_side": sc.spawn_side,
                **self._scenario_info}
        if self.replay is not None:
            info["replayed"] = self.replay.replayed
        return self.observer.observe(self._held), info

    def _apply_phase_rules(self, ph: Any) -> None:
        self._collision_penalty = float(ph.collision_penalty)
        self._collision_terminal = bool(ph.collision_terminal)

    # ------------------------------------------------------------------------------------------------ step
    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply one decision for ``decision_period`` physics ticks (§4.2.2: 20 Hz physics, 5 Hz decisions)."""
        if self.scenario is None:
            raise RuntimeError("call reset() before step()")
        if self._episode_over:
            raise EpisodeOverError()
        throttle, steer, brake, reverse = self._command(action)
        braked = steered = False
        if self.assist is not None:
            throttle, steer, brake, braked, steered = assist_decision(
                self.assist, self.sim, throttle, steer, brake, reverse, self._ticks, self._steer_fallback,
                self._last_steer)
            if braked:
                self._assist_brakes += 1
            elif steered:
                self._assist_steers += 1
        self._held = self._held + 1 if braked else 0
        self._last_steer = steer

        sim = self.sim
        x0, y0, _ = sim.pose
        contact, arrived, reason, x, y, yaw = self._drive(throttle, steer, brake, reverse, x0, y0)
        termination = self.termination
        side = self.scenario.spawn_side
        if reason is None and side and termination.past_far_side(x, side):
            reason = "far_side"
        terminated = reason is not None
        truncated = not terminated and termination.timed_out(self._steps)

        lid = self.lidar.scan(x, y, yaw)
        self.last_lidar = lid
        lid_min = float(lid.min())
        clearance = float((lid - self._outline).min())
        dist, dx, dy = self.reward_fn.guidance(x, y)
        align_deg = termination.alignment_error_deg(yaw)
        speed = sim.speed
        components = self.reward_fn.components(x, yaw, dist, dx, dy, contact, reason, align_deg, side, speed,
                                               clearance, braked or steered, self._steps)
        reward = total(components)
        if truncated:
            reason = "timeout"

        if lid_min < self._min_lidar:
            self._min_lidar = lid_min
        self.observer.push(lid, x, y, yaw, sim.velocity, sim.yaw_rate)
        self.trajectory.append((x, y, yaw, reverse))
        info = self._info(components, contact, arrived, dist, align_deg, lid_min, clearance, speed, reverse,
                          braked, steered, math.hypot(x - x0, y - y0), reason)
        self._episode_over = terminated or truncated
        return self.observer.observe(self._held), reward, terminated, truncated, info

    def _command(self, action: np.ndarray) -> tuple[float, float, float, bool]:
        """(throttle, steering, brake, reverse) of an action (module docstring), counting gear changes."""
        a = check_action(self.action_space, action).tolist()
        throttle = min(max(a[0], 0.0), 1.0)
        steer = min(max(a[1], -1.0), 1.0)
        brake = min(max(a[2], 0.0), 1.0)
        reverse = a[3] > 0.0
        if self._gear is not None and reverse != self._gear:
            self._gear_changes += 1
        self._gear = reverse
        return throttle, steer, brake, reverse

    def _arrival(self, x: float, y: float, yaw: float) -> tuple[bool, str | None]:
        """In the slot, and the reason it ends the episode (``Termination.arrival``: none while it may not yet)."""
        termination = self.termination
        if not termination.in_target(x, y, yaw):
            return False, None
        return True, termination.arrival(yaw, self.sim.speed)

    def _info(self, components: dict[str, float], contact: bool, arrived: bool, dist: float, align_deg: float,
              lid_min: float, clearance: float, speed: float, reverse: bool, braked: bool, steered: bool,
              step_path: float, reason: str | None) -> dict[str, Any]:
        """The step's info; with the episode's ``reason`` (its last step) also the episode summary."""
        info: dict[str, Any] = {
            "reward_components": components,
            "step_collision": contact,
            "in_slot": arrived,
            "distance_to_target_m": dist,
            "alignment_error_deg": align_deg,
            "min_lidar_m": lid_min,
            "clearance_m": clearance,
            "speed_mps": speed,
            "reverse": reverse,
            "assist_brake": braked,
            "assist_steer": steered,
            "step_path_m": step_path,
            "phase": self._phase,
        }
        if reason is not None:
            if self.replay is not None:
                self.replay.record(reason == "success")
            info.update(self._episode_summary(reason, {"final_alignment_error_deg": align_deg,
                                                       "final_distance_m": dist}))
        return info

    # ------------------------------------------------------------------------------------------ planning
    def planning_goal(self) -> GoalWindow:
        """The target slot grown by ``rules.slot_margin_m`` (``Termination.in_target``), on the target's heading
        or, with ``rules.heading_symmetric_slot``, either; backed where the layout's slots are a comb."""
        t, v, m = self.target, self.config.vehicle, self.rules.slot_margin_m
        headings = (self._tyaw, self._tyaw + math.pi) if self.rules.heading_symmetric_slot else (self._tyaw,)
        return GoalWindow(t.cx, t.cy, t.yaw, 0.5 * (t.length + 2 * m - v.length_m),
                          0.5 * (t.width + 2 * m - v.width_m), headings, backed=self.lot.comb)

    def drive_action(self, throttle: float, steer: float, brake: float, reverse: bool) -> np.ndarray:
        """(throttle, steering, brake, reverse) in the module docstring's action layout (-1: off / forward)."""
        return np.array([throttle if throttle > 0 else -1.0, steer, brake if brake > 0 else -1.0,
                         1.0 if reverse else -1.0], dtype=np.float32)

    # --------------------------------------------------------------------------------------------- helpers
    def _contacted_object(self) -> str:
        """One of ``COLLISION_OBJECTS`` for the sim's last contact."""
        npv = self.sim.contacted_npv()
        if npv is None:
            return "wall"
        return "adjacent_car" if npv in adjacent_slots(self.config.layout, self.scenario.target_index) else "parked_car"

    # ------------------------------------------------------------------------------------------- rendering
    def close(self) -> None:
        """Release the renderer, if any."""
        self._renderer = None
