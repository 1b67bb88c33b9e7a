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
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from parking.brake_assist import STEER_FALLBACKS, BrakeAssist
from parking.config import ParkingEnvConfig, check_phase, max_yaw_rate
from parking.errors import ParkingConfigError
from parking.geometry import axis_error, wrap_angle
from parking.guidance import PathGuide
from parking.layouts import Scenario, adjacent_slots, build_geometry, npv_corners, sample_scenario
from parking.lidar import Lidar
from parking.replay import FailedScenarioReplay
from parking.sim import ParkingSim
from toolkit.spaces import EpisodeOverError, check_action

REWARD_COMPONENTS: tuple[str, ...] = ("distance", "heading", "collision", "goal", "alignment", "far_side",
                                      "forward_pass", "clearance", "assist")
ASSIST_HOLD_INPUTS = 2  # obs.assist_hold: held (0/1) and decisions held in a row / obs.assist_hold_scale
TERMINATION_REASONS: tuple[str, ...] = ("success", "collision", "misaligned_arrival", "far_side", "timeout")
# The spawn, in the reset's and the final step's info: parked cars, start distance and clearance [m].
SCENARIO_KEYS: tuple[str, ...] = ("n_npvs", "start_distance_m", "start_clearance_m")
# What the first contact of an episode was with ("" if none): where the collisions come from.
COLLISION_OBJECTS: tuple[str, ...] = ("wall", "adjacent_car", "parked_car")


class ParkingEnv(gym.Env):
    """A parking lot with one ego car; see the module docstring for spaces and reward.

    Construct with a layout name and optionally a full :class:`ParkingEnvConfig`, a curriculum ``phase``
    (1-3; default 3 = evaluation conditions), the ``observation_mode``, ``n_rays``, or dotted ``overrides``
    such as ``{"reward.heading_symmetric": True}``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}  # 5 Hz decisions (§4.2.2)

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
        extra: dict[str, Any] = dict(overrides or {})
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
        self.geometry = build_geometry(cfg.layout)
        self.rules = cfg.layout_rules
        self._phase = cfg.phase
        self._pending_phase: int | None = None

        v = cfg.vehicle
        self.sim = ParkingSim(v, cfg.sim, self.geometry.walls)
        self.lidar = Lidar(cfg.lidar.n_rays, cfg.lidar.range_m)
        self.assist = BrakeAssist(v.length_m, v.width_m, cfg.assist.margin_m) if cfg.assist.enabled else None
        rp = cfg.replay
        self.replay = (FailedScenarioReplay(rp.failed_probability, rp.capacity, rp.max_plays)
                       if rp.failed_probability > 0 else None)
        self._n_rays = cfg.lidar.n_rays
        self._ego_frame = cfg.obs.mode == "ego_frame"
        self._lot_pose = cfg.obs.lot_pose
        self._near_target = cfg.obs.near_target_m > 0
        self._path_ahead = cfg.obs.path_ahead
        self._path_reward = cfg.reward.guidance == "free_space_path"
        per_frame = (self._n_rays + (9 if self._ego_frame else 7) + (4 if self._lot_pose else 0)
                     + (2 if self._near_target else 0) + (3 if self._path_ahead else 0))
        self._frames = np.zeros((cfg.obs.n_stack, per_frame), dtype=np.float32)
        self._hold_scale = cfg.obs.assist_hold_scale if cfg.obs.assist_hold else 0  # 0: not observed
        n_obs = cfg.obs.n_stack * per_frame + (ASSIST_HOLD_INPUTS if self._hold_scale else 0)
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(n_obs,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)

        # Normalisation scales (see module docstring).
        self._pos_scale = max(self.geometry.width_m, self.geometry.height_m)
        self._v_scale = max(v.max_speed_mps, v.max_reverse_speed_mps)
        self._a_scale = v.max_brake_mps2
        self._w_scale = max_yaw_rate(v)
        self._inv_range = 1.0 / cfg.lidar.range_m
        self._lot_half = (0.5 * self.geometry.width_m, 0.5 * self.geometry.height_m)  # obs.lot_pose
        self._near_gain = self._pos_scale / cfg.obs.near_target_m if self._near_target else 0.0
        self._ahead_scale = cfg.reward.guidance_lookahead_m + cfg.reward.guidance_resolution_m  # obs.path_ahead
        # Distance from the lidar (the body's centre) to the ego's outline along each ray.
        ang = self.lidar.angles
        with np.errstate(divide="ignore"):
            self._outline = np.minimum(0.5 * v.length_m / np.abs(np.cos(ang)), 0.5 * v.width_m / np.abs(np.sin(ang)))
        self._dist_scale = cfg.reward.distance_scale_m or self.geometry.diagonal_m
        self._decision_dt = cfg.sim.decision_dt
        self._max_pass_step = v.max_speed_mps * self._decision_dt  # most progress one decision can make

        self.scenario: Scenario | None = None
        self._steps = 0
        self.trajectory: list[tuple[float, float, float, bool]] = []
        self.last_lidar = np.full(self._n_rays, cfg.lidar.range_m)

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
        if self._pending_phase is not None:
            self._phase, self._pending_phase = self._pending_phase, None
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
            if cfg.layout == "parallel":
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
        self._tc, self._ts = math.cos(t.yaw), math.sin(t.yaw)
        rw = cfg.reward
        self._guide = None
        if self._path_reward or self._path_ahead:
            g = self.geometry
            self._guide = PathGuide(npvs, g.width_m, g.height_m, (t.cx, t.cy), 0.5 * cfg.vehicle.width_m,
                                    rw.guidance_resolution_m, rw.guidance_lookahead_m,
                                    rw.guidance_narrow_weight, rw.guidance_narrow_margin_m)
        m = self.rules.slot_margin_m
        self._half_len_lim = 0.5 * t.length + m
        self._half_wid_lim = 0.5 * t.width + m

        self._steps = 0
        self._episode_over = False
        self._gear: bool | None = None
        self._gear_changes = 0
        self._assist_brakes = 0
        self._assist_steers = 0
        self._last_steer: float | None = None  # the steering the last decision drove with
        self._held = 0  # consecutive braked decisions (obs.assist_hold)
        self._path = 0.0
        self._collision_steps = 0
        self._collision_object = ""
        self._best_pass = 0.0
        self._vx_prev, self._vy_prev = self.sim.velocity
        self.trajectory = [(x, y, yaw, False)]
        lid = self.lidar.scan(x, y, yaw)
        self.last_lidar = lid
        self._min_lidar = float(lid.min())
        self._write_frame(self._frames[-1], lid, x, y, yaw, 0.0, 0.0)
        self._frames[:-1] = self._frames[-1]
        # How hard the scenario is, for breaking evaluation results down (repeated in the final step's info).
        self._scenario_info = {"n_npvs": len(sc.npv_slots),
                               "start_distance_m": math.hypot(x - t.cx, y - t.cy),
                               "start_clearance_m": self._clearance_in_range(lid)}
        info = {"phase": self._phase, "target_index": sc.target_index, "spawn_side": sc.spawn_side,
                **self._scenario_info}
        if self.replay is not None:
            info["replayed"] = self.replay.replayed
        return self._observation(), info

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
        a = check_action(self.action_space, action).tolist()  # (throttle, steering, brake, reverse)
        throttle = min(max(a[0], 0.0), 1.0)
        steer = min(max(a[1], -1.0), 1.0)
        brake = min(max(a[2], 0.0), 1.0)
        reverse = a[3] > 0.0
        if self._gear is not None and reverse != self._gear:
            self._gear_changes += 1
        self._gear = reverse

        cfg = self.config
        rules = self.rules
        sim = self.sim
        ticks = cfg.sim.decision_period
        braked = steered = False
        if self.assist is not None and self.assist.must_brake(
                sim.pose, sim.predict(throttle, steer, brake, reverse, ticks)):
            safe = self._safe_steer(throttle, steer, brake, reverse) if cfg.assist.steer_fallback else None
            if safe is None:
                braked = True
                throttle, brake = 0.0, 1.0
                self._assist_brakes += 1
                if cfg.assist.steer_fallback and self._last_steer is not None:
                    # The last decision was checked braking to rest on its own steering: stop on that arc, not
                    # on a new one the check has not seen.
                    steer = self._last_steer
            else:
                steered = True
                steer = safe
                self._assist_steers += 1
        self._held = self._held + 1 if braked else 0
        self._last_steer = steer
        x0, y0, _ = sim.pose
        contact = False
        arrived = False
        reason: str | None = None
        x, y, yaw = x0, y0, 0.0
        for _ in range(ticks):
            hit = sim.tick(throttle, steer, brake, reverse)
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
            if self._in_target(x, y, yaw):
                arrived = True
                err = axis_error(yaw, self._tyaw, rules.heading_symmetric_slot)
                ok_angle = (rules.success_max_alignment_deg is None
                            or math.degrees(err) < rules.success_max_alignment_deg)
                ok_speed = rules.success_max_speed_mps is None or abs(sim.speed) <= rules.success_max_speed_mps
                if ok_angle and ok_speed:
                    reason = "success"
                    break
                if not ok_angle and rules.misaligned_arrival_terminates:
                    reason = "misaligned_arrival"
                    break
        self._steps += 1
        if contact:
            self._collision_steps += 1

        rw = cfg.reward
        dx, dy = self._tx - x, self._ty - y
        dist = math.hypot(dx, dy)
        if self._path_reward:
            dist, ax, ay = self._guide.query(x, y)
            dx, dy = ax - x, ay - y
        r_distance = -rw.distance_weight * min(dist / self._dist_scale, 1.0)
        if dist > rw.heading_min_distance_m:
            ang = abs(wrap_angle(math.atan2(dy, dx) - yaw))
            if rw.heading_symmetric and ang > 0.5 * math.pi:
                ang = math.pi - ang
            r_heading = -rw.heading_weight * ang / math.pi
        else:
            r_heading = 0.0
        r_collision = -self._collision_penalty if contact and self._collision_penalty else 0.0
        align_err = axis_error(yaw, self._tyaw, rules.heading_symmetric_slot)
        align_deg = math.degrees(align_err)
        r_goal = 0.0
        r_align = 0.0
        if reason in ("success", "misaligned_arrival"):
            r_goal = rw.goal_reward if reason == "success" else 0.0  # §4.3.1: goal nullified if misaligned
            r_align = rw.alignment_reward * max(0.0, 1.0 - align_deg / rw.alignment_zero_error_deg)
        r_far = 0.0
        r_pass = 0.0
        side = self.scenario.spawn_side
        if side != 0 and reason is None:
            progress = -side * (x - self._tx)  # distance past the target centre, towards the far side
            if rules.far_side_offset_m is not None and progress > rules.far_side_offset_m:
                reason = "far_side"
                r_far = -rw.far_side_penalty
            elif rules.forward_pass_zone_m is not None and progress > 0.0 and sim.speed > 0.0:
                best = min(progress, rules.forward_pass_zone_m)
                if best > self._best_pass:
                    r_pass = rw.forward_pass_weight * min((best - self._best_pass) / self._max_pass_step, 1.0)
                    self._best_pass = best

        if rw.charge_dense_after_failure and reason in ("collision", "far_side"):
            rest = (r_distance + r_heading) * (cfg.sim.max_episode_steps - self._steps)
            if reason == "collision":
                r_collision += rest
            else:
                r_far += rest
        terminated = reason is not None
        truncated = not terminated and self._steps >= cfg.sim.max_episode_steps
        if truncated:
            reason = "timeout"
        lid = self.lidar.scan(x, y, yaw)
        self.last_lidar = lid
        lid_min = float(lid.min())
        clearance = float((lid - self._outline).min())
        r_clear = 0.0
        if rw.clearance_weight and clearance < rw.clearance_margin_m:
            r_clear = -rw.clearance_weight * min(1.0 - clearance / rw.clearance_margin_m, 1.0)
        r_assist = -cfg.assist.brake_penalty if (braked or steered) and cfg.assist.brake_penalty else 0.0
        reward = r_distance + r_heading + r_collision + r_goal + r_align + r_far + r_pass + r_clear + r_assist

        if lid_min < self._min_lidar:
            self._min_lidar = lid_min
        vx, vy = sim.velocity
        ax = (vx - self._vx_prev) / self._decision_dt
        ay = (vy - self._vy_prev) / self._decision_dt
        self._vx_prev, self._vy_prev = vx, vy
        fr = self._frames
        fr[:-1] = fr[1:]
        self._write_frame(fr[-1], lid, x, y, yaw, ax, ay)
        self.trajectory.append((x, y, yaw, reverse))

        info: dict[str, Any] = {
            "reward_components": {"distance": r_distance, "heading": r_heading, "collision": r_collision,
                                  "goal": r_goal, "alignment": r_align, "far_side": r_far,
                                  "forward_pass": r_pass, "clearance": r_clear, "assist": r_assist},
            "step_collision": contact,
            "in_slot": arrived,
            "distance_to_target_m": dist,
            "alignment_error_deg": align_deg,
            "min_lidar_m": lid_min,
            "clearance_m": clearance,
            "speed_mps": sim.speed,
            "reverse": reverse,
            "assist_brake": braked,
            "assist_steer": steered,
            "step_path_m": math.hypot(x - x0, y - y0),
            "phase": self._phase,
        }
        if terminated or truncated:
            if self.replay is not None:
                self.replay.record(reason == "success")
            info.update({
                "success": reason == "success",
                "is_success": reason == "success",
                "collision": self._collision_steps > 0,
                "timeout": reason == "timeout",
                "termination_reason": reason,
                "episode_length": self._steps,
                "episode_length_s": self._steps * self._decision_dt,
                "final_alignment_error_deg": align_deg,
                "final_distance_m": dist,
                "gear_changes": self._gear_changes,
                "assist_brakes": self._assist_brakes,
                "assist_steers": self._assist_steers,
                "path_length_m": self._path,
                "min_lidar_distance_m": self._min_lidar,
                "collision_steps": self._collision_steps,
                "collision_object": self._collision_object,
                **self._scenario_info,
            })
        self._episode_over = terminated or truncated
        return self._observation(), reward, terminated, truncated, info

    # --------------------------------------------------------------------------------------------- helpers
    def _observation(self) -> np.ndarray:
        """The stacked frames, then (obs.assist_hold) whether the assist held the last decision, and how long."""
        obs = self._frames.flatten()
        if not self._hold_scale:
            return obs
        held = self._held
        return np.append(obs, np.float32((held > 0, min(held / self._hold_scale, 1.0))))

    def _safe_steer(self, throttle: float, steer: float, brake: float, reverse: bool) -> float | None:
        """The steering of ``STEER_FALLBACKS`` nearest to ``steer`` that the assist lets through, if any."""
        sim, ticks = self.sim, self.config.sim.decision_period
        for candidate in sorted(STEER_FALLBACKS, key=lambda c: abs(c - steer)):
            if candidate != steer and not self.assist.must_brake(
                    sim.pose, sim.predict(throttle, candidate, brake, reverse, ticks)):
                return candidate
        return None

    def _contacted_object(self) -> str:
        """One of ``COLLISION_OBJECTS`` for the sim's last contact."""
        npv = self.sim.contacted_npv()
        if npv is None:
            return "wall"
        return "adjacent_car" if npv in adjacent_slots(self.config.layout, self.scenario.target_index) else "parked_car"

    def _clearance_in_range(self, lid: np.ndarray) -> float:
        """The nearest lidar hit beyond the ego's outline; the lidar range if no ray hits anything."""
        hit = lid < self.lidar.range_m
        return float((lid[hit] - self._outline[hit]).min()) if hit.any() else float(self.lidar.range_m)

    def _in_target(self, x: float, y: float, yaw: float) -> bool:
        """All four ego corners inside the target slot grown by the margin (pure math: runs every tick)."""
        c, s = self._tc, self._ts
        dx, dy = x - self._tx, y - self._ty
        lon = c * dx + s * dy
        lat = -s * dx + c * dy
        hl_lim, hw_lim = self._half_len_lim, self._half_wid_lim
        if abs(lon) > hl_lim or abs(lat) > hw_lim:
            return False
        v = self.config.vehicle
        rel = yaw - self._tyaw
        cr, sr = math.cos(rel), math.sin(rel)
        hl, hw = 0.5 * v.length_m, 0.5 * v.width_m
        # Extent of the rotated car box along the slot axes.
        ext_lon = abs(cr) * hl + abs(sr) * hw
        ext_lat = abs(sr) * hl + abs(cr) * hw
        return abs(lon) + ext_lon <= hl_lim and abs(lat) + ext_lat <= hw_lim

    def _write_frame(self, row: np.ndarray, lidar: np.ndarray, x: float, y: float, yaw: float, ax: float,
                     ay: float) -> None:
        """Fill one observation frame (see module docstring) in place; every value clipped to [-1, 1]."""
        vx, vy = self.sim.velocity
        w = self.sim.yaw_rate
        dx, dy = self._tx - x, self._ty - y
        ps, vs, acs = self._pos_scale, self._v_scale, self._a_scale
        if self._ego_frame:
            c, s = math.cos(yaw), math.sin(yaw)
            rel = self._tyaw - yaw
            k = 2.0 if self.rules.heading_symmetric_slot else 1.0  # symmetric slot: 180°-periodic features
            tail = (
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
            length, px, py = self._guide.query(x, y)
            px, py = (px - x) / self._ahead_scale, (py - y) / self._ahead_scale
            if self._ego_frame:
                c, s = math.cos(yaw), math.sin(yaw)
                px, py = c * px + s * py, -s * px + c * py
            tail += (px, py, length / ps)
        n = self._n_rays
        np.multiply(lidar, self._inv_range, out=row[:n], casting="unsafe")  # lidar is within [0, range]
        row[n:] = [-1.0 if v < -1.0 else (1.0 if v > 1.0 else v) for v in tail]

    # ------------------------------------------------------------------------------------------- rendering
    def render(self) -> np.ndarray | None:
        """Bird's-eye RGB frame (slots, target, NPVs, lidar rays, trajectory) when render_mode='rgb_array'."""
        if self.render_mode != "rgb_array":
            return None
        from parking.render import render_frame

        return render_frame(self)

    def close(self) -> None:
        """Release the renderer, if any."""
        self._renderer = None
