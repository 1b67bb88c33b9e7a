"""The two Unity scenes of thesis §4.1.1 on the pymunk simulator: the garage and the random obstacles.

``gym.make("parking/Garage-v0")`` and ``gym.make("parking/Obstacles-v0", level=6)`` (``parking.SCENE_ENV_IDS``)
give :class:`SceneEnv`, which shares the car, physics and lidar of the CARLA lots (``parking.sim``,
``parking.lidar``) but has §4.1's own task:

* car 4.90 x 1.90 m (§4.1.1's collider), lidar 360° at 10° (36 rays) over 5 m;
* action Box(-1, 1, (3,)) = (motor, steering, brake) (Table 4.1's three outputs): the motor torque is signed
  (forward and reverse, §4.1.1's [-400, 400] Nm) and drives the reverse gear while negative; steering is a
  fraction of ±π/6; the brake ``max(a, 0)``;
* observation: the frames of ``parking.env`` (lidar / range, target - ego, velocity, acceleration, yaw rate;
  ``obs.mode="ego_frame"``, ``obs.lot_pose`` and ``obs.near_target_m`` as there), 5 stacked;
* reward Eq. (4.4), each term in ``info["reward_components"]`` every step: distance ``c1 c2 d²`` and heading
  ``c1 c3 (1 - cos θ) / (d + 1)`` (d the Manhattan distance to the target [m], θ between the heading and the
  ego-target vector), their sum clipped to [-2, 0]; collision (-the stage's penalty per decision with a contact);
  goal on success with an alignment bonus; the obstacles scene adds low_speed, a penalty per slow decision;
* stages (curriculum phases, ``set_phase``): garage 1 = the one training lot, collisions -1 and free; 2 = any of
  the 10 lots, collisions -10 and terminal (§4.1.1, subexperiment 3); obstacles: one stage per level of
  Table 4.5 up to ``level``, collisions -1 and terminal throughout. The default phase is the last, the test.

Success: garage, the whole car inside the open lot (any alignment the walls admit); obstacles, the car's centre
within ``obstacles.target_radius_m`` of the target point.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from gymnasium import spaces

from parking.camera import CameraConfig, TopDownCamera
from parking.config import LidarConfig, ObservationConfig, SimConfig, VehicleConfig, check_phase
from parking.env import EgoCarEnv
from parking.errors import ParkingConfigError
from parking.garage import GarageConfig, door_corners, garage_geometry
from parking.geometry import polygons_overlap, rect_corners, wrap_angle
from parking.goal_window import GoalWindow
from parking.layouts import LayoutGeometry, Scenario, Slot, ego_in_slot
from parking.observation import ParkingObservation
from parking.obstacles import (
    FINAL_LEVEL,
    OBSTACLE_LEVELS,
    ObstacleFieldConfig,
    check_level,
    field_geometry,
    sample_obstacle_scene,
)
from toolkit.config_values import updated
from toolkit.spaces import EpisodeOverError, check_action

SCENE_NAMES: tuple[str, ...] = ("garage", "obstacles")
CAMERA = "camera"  # the observation mode of §4.1.1's subexperiment 2
CAMERA_STATE = 8  # Table 4.1: "+ 8", the 2D distance to the goal, speed, heading and goal heading
SCENE_REWARD_COMPONENTS: tuple[str, ...] = ("distance", "heading", "collision", "goal", "alignment", "low_speed")
# §4.1.1: "When the goal is achieved with a rate greater than 99.5%, the second stage starts"; the obstacle levels
# switch "once the agent masters a difficulty level", "as in the first experiment": the same criterion.
SCENE_SUCCESS_THRESHOLD = 0.995
# Design choice: the smallest window in which 99.5% is not 100% (199 of 200).
SCENE_WINDOW = 200


@dataclass(frozen=True)
class Eq44RewardConfig:
    """Reward of Eq. (4.4) (§4.1.1) and the obstacles scene's low-speed penalty."""

    c1: float = 0.01  # §4.1.1, Eq. (4.4)
    c2: float = -0.01  # §4.1.1
    c3: float = -1.5  # §4.1.1
    distance: Literal["manhattan", "euclidean"] = "manhattan"  # §4.1.1: "We use the Manhattan distance"
    dense_min: float = -2.0  # §4.1.1: "The dense reward is normalized in the [-2, 0] interval" (here: clipped)
    # Design choice: Eq. (4.4) prints 0 for the goal, but the text says "the second one rewards the achievement
    # of the goal"; +1 mirrors the -1 of a collision.
    goal_reward: float = 1.0
    # §4.1.1: "An additional goal reward is added proportionally to the final alignment of the vehicle to the
    # parking lot": bonus x |cos| of the angle between car and lot axes (Eq. (4.3)'s |alignment|, a dot product).
    # The obstacles scene's target is a point without an axis: no bonus there. Size: design choice, as the goal.
    alignment_bonus: float = 1.0
    # §4.1.1 adds "a low-speed penalty" for the obstacles scene (agents stopping short of the target); its size
    # is not given. Design choice: c1 per decision below the speed threshold (the dense terms' weight).
    low_speed_penalty: float = 0.0
    low_speed_threshold_mps: float = 0.5  # design choice: at 0.5 m/s the last 5 m would take 10 s
    # Not in the thesis (as ``reward.charge_dense_after_failure`` for the lots): a terminal collision also carries
    # the crash decision's dense reward for every decision left to the timeout, so a crash never costs less than
    # waiting there. Taken literally, Eq. (4.4) with d in metres charges ~-0.36 a decision 60 m out in the 80 m
    # field, ~-86 over an episode against -1 for a wall (docs/findings.md, "Garage and obstacle layouts").
    charge_dense_after_crash: bool = False

    def validate(self) -> None:
        """Refuse penalties of the wrong sign (Eq. (4.4)'s c2, c3 are negative)."""
        if self.c1 < 0 or self.c2 > 0 or self.c3 > 0:
            raise ParkingConfigError("reward: Eq. (4.4) needs c1 >= 0, c2 <= 0, c3 <= 0")
        if self.distance not in ("manhattan", "euclidean"):
            raise ParkingConfigError(f"reward.distance must be 'manhattan' or 'euclidean', got {self.distance!r}")
        if self.dense_min >= 0:
            raise ParkingConfigError("reward.dense_min must be < 0")
        for name in ("goal_reward", "alignment_bonus", "low_speed_penalty", "low_speed_threshold_mps"):
            if getattr(self, name) < 0:
                raise ParkingConfigError(f"reward.{name} must be >= 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class SceneStage:
    """One curriculum stage of a §4.1 scene."""

    name: str
    collision_penalty: float  # magnitude of the collision reward (applied as -penalty)
    collision_terminal: bool
    all_lots: bool = True  # garage: any of the 10 lots is the target (False: garage.training_lot only)
    n_obstacles: int = 0  # obstacles: the Table 4.5 level, by its number of obstacles


GARAGE_STAGES: tuple[SceneStage, ...] = (
    # §4.1.1 stage 1: "the agent is trained to reach a single target lot. Collisions are penalized but do not
    # terminate the episode"; Eq. (4.4): -1
    SceneStage("one_lot_soft_collisions", collision_penalty=1.0, collision_terminal=False, all_lots=False),
    # §4.1.1 stage 2: "the other 9 targets are randomly activated, collisions become terminal events ... the
    # reward decreases from -1 to -10"
    SceneStage("all_lots_terminal_collisions", collision_penalty=10.0, collision_terminal=True, all_lots=True),
)


def obstacle_stages(level: int) -> tuple[SceneStage, ...]:
    """Table 4.5's levels up to ``level`` as curriculum stages; collisions -1 (Eq. (4.4)) and terminal (§4.1.1:
    "collisions are terminal since the training outset" for the agent trained at the final level directly)."""
    check_level(level)
    return tuple(SceneStage(f"level{OBSTACLE_LEVELS[k].table_level}_{k}_obstacles", 1.0, True, n_obstacles=k)
                 for k in OBSTACLE_LEVELS if k <= level)


@dataclass(frozen=True)
class SceneEnvConfig:
    """Full configuration of a §4.1 scene env; ``scene_config`` gives the thesis presets."""

    scene: str = "garage"
    level: int = FINAL_LEVEL  # obstacles only: the last curriculum stage (Table 4.5, by number of obstacles)
    vehicle: VehicleConfig = field(default_factory=lambda: VehicleConfig(width_m=1.90))  # §4.1.1: 4.90 x 1.90 m
    sim: SimConfig = field(default_factory=SimConfig)  # the CARLA lots' 20 Hz / 5 Hz, 240 decisions (§4.2.2)
    lidar: LidarConfig = field(default_factory=lambda: LidarConfig(n_rays=36, range_m=5.0))  # §4.1.1: 10°, 5 m
    obs: ObservationConfig = field(default_factory=ObservationConfig)
    reward: Eq44RewardConfig = field(default_factory=Eq44RewardConfig)
    garage: GarageConfig = field(default_factory=GarageConfig)
    obstacles: ObstacleFieldConfig = field(default_factory=ObstacleFieldConfig)
    # §4.1.1 subexperiment 2: the camera replaces the lidar frames in the observation (parking.camera); None: off.
    # An override may give True (the default camera) or its fields.
    camera: CameraConfig | None = None
    phase: int | None = None  # 1-based stage; None = the last (the test conditions)

    def __post_init__(self) -> None:
        if isinstance(self.camera, bool | dict):
            camera = CameraConfig(**self.camera) if isinstance(self.camera, dict) else CameraConfig()
            object.__setattr__(self, "camera", camera if self.camera else None)
        if self.phase is None:
            object.__setattr__(self, "phase", len(self.phases))
        self.validate()

    @property
    def phases(self) -> tuple[SceneStage, ...]:
        """The scene's curriculum stages."""
        return GARAGE_STAGES if self.scene == "garage" else obstacle_stages(self.level)

    def validate(self) -> None:
        """Validate every section; raises ParkingConfigError."""
        check_scene_name(self.scene)
        check_level(self.level)
        if self.scene != "obstacles" and self.level != FINAL_LEVEL:
            raise ParkingConfigError("level chooses the obstacles scene's difficulty: it needs scene 'obstacles'")
        for section in (self.vehicle, self.sim, self.lidar, self.obs, self.reward, self.garage, self.obstacles,
                        self.camera):
            if section is not None:
                section.validate()
        if self.obs.path_ahead or self.obs.assist_hold:
            raise ParkingConfigError("obs.path_ahead and obs.assist_hold are not available in the §4.1 scenes")
        assert self.phase is not None
        check_phase(self.phase, len(self.phases))

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> SceneEnvConfig:
        """From plain (JSON) values, e.g. a run's recorded ``env`` settings (``toolkit.config_values.resolved``):
        the sections as mappings (a partial one keeps the scene's defaults), the camera as its fields."""
        return updated(cls(**{key: values[key] for key in ("scene", "level") if key in values}), values)

    def with_overrides(self, overrides: Mapping[str, Any]) -> SceneEnvConfig:
        """A copy with dotted overrides (``{"reward.c3": -1.0, "phase": 1}``); unknown keys are refused."""
        top: dict[str, Any] = {}
        for key, value in overrides.items():
            sec, _, sub = key.partition(".")
            fields = {f.name: f for f in dataclasses.fields(self)}
            if sec not in fields:
                raise ParkingConfigError(f"unknown config key {key!r}; valid options: {', '.join(sorted(fields))}")
            if not sub:
                top[sec] = value
                continue
            obj = top.get(sec, getattr(self, sec))
            if sec == "camera" and not dataclasses.is_dataclass(obj):  # a camera field switches the camera on
                obj = CameraConfig()
            if not dataclasses.is_dataclass(obj):
                raise ParkingConfigError(f"config key {sec!r} has no fields (got {key!r})")
            valid = {f.name for f in dataclasses.fields(obj)}
            if sub not in valid:
                raise ParkingConfigError(f"unknown config key {sec}.{sub!r}; valid options: {', '.join(sorted(valid))}")
            top[sec] = dataclasses.replace(obj, **{sub: tuple(value) if isinstance(value, list) else value})
        if "level" in top and "phase" not in top:
            top["phase"] = None  # the new level's last stage
        return dataclasses.replace(self, **top)


def check_scene_name(scene: str) -> None:
    """Raise a ParkingConfigError naming the valid scenes if ``scene`` is not one of them."""
    if scene not in SCENE_NAMES:
        raise ParkingConfigError(f"unknown §4.1 scene {scene!r}; valid options: {', '.join(SCENE_NAMES)}")


def scene_config(scene: str, level: int | None = None) -> SceneEnvConfig:
    """The thesis's preset of a scene: the garage (Eq. (4.4)) or the obstacles at ``level`` (Eq. (4.4) plus the
    low-speed penalty of §4.1.1)."""
    check_scene_name(scene)
    if scene == "garage":
        if level is not None:
            raise ParkingConfigError("level chooses the obstacles scene's difficulty; the garage has none")
        return SceneEnvConfig(scene="garage")
    reward = Eq44RewardConfig(low_speed_penalty=0.01)  # §4.1.1 low-speed penalty; size: Eq44RewardConfig
    return SceneEnvConfig(scene="obstacles", level=FINAL_LEVEL if level is None else level, reward=reward)


class SceneEnv(EgoCarEnv):
    """A §4.1 scene with one ego car; see the module docstring for spaces, reward and stages.

    Construct with a scene name (or a full :class:`SceneEnvConfig`) and optionally ``level`` (obstacles),
    ``phase`` (1-based stage), ``observation_mode``, ``n_rays`` or dotted ``overrides``. The phase switch, the
    physics ticks of a decision, the episode summary and the renderer are ``parking.env.EgoCarEnv``'s, the
    observation frames ``parking.observation.ParkingObservation``'s, as in the CARLA lots.
    """

    def __init__(self, scene: str | None = None, config: SceneEnvConfig | None = None, level: int | None = None,
                 phase: int | None = None, observation_mode: str | None = None, n_rays: int | None = None,
                 overrides: Mapping[str, Any] | None = None, render_mode: str | None = None) -> None:
        if config is not None and not isinstance(config, SceneEnvConfig):
            raise ParkingConfigError(f"config must be a SceneEnvConfig, got {type(config).__name__}")
        if config is not None and scene is not None and scene != config.scene:
            raise ParkingConfigError(f"scene {scene!r} conflicts with config.scene {config.scene!r}")
        cfg = config if config is not None else scene_config(scene or "garage", level)
        extra: dict[str, Any] = dict(overrides or {})
        if config is not None and level is not None:
            extra["level"] = level
        if observation_mode == CAMERA:  # the lidar frames give way to the image and the state values
            extra, observation_mode = {"camera": True, **extra}, None
        self._configure(cfg, extra, phase, observation_mode, n_rays, render_mode)
        cfg = self.config
        self._garage = cfg.scene == "garage"
        self.geometry: LayoutGeometry = garage_geometry(cfg.garage) if self._garage else field_geometry(cfg.obstacles)
        assert cfg.phase is not None
        self._phase = cfg.phase
        self._pending_phase: int | None = None

        v = cfg.vehicle
        self._build_car(v, cfg.sim, cfg.lidar, self.geometry.walls)
        # The frames of parking.env: the target's axis is the open lot's, 180°-periodic (the obstacles' target
        # point has axis 0, so ego_frame's axis features give the heading); no route (obs.path_ahead refused).
        self.observer = ParkingObservation(cfg.obs, cfg.lidar, v, cfg.sim.decision_dt, self.geometry,
                                           symmetric_slot=True)
        self.observation_space: spaces.Space[Any] = self.observer.space
        self.camera: TopDownCamera | None = None
        if cfg.camera is not None:
            g = self.geometry
            self.camera = TopDownCamera(g.width_m, g.height_m, cfg.camera)
            self._state_scale = (max(g.width_m, g.height_m), max(v.max_speed_mps, v.max_reverse_speed_mps))
            self.observation_space = spaces.Dict({
                "image": spaces.Box(0, 255, self.camera.shape, dtype=np.uint8),
                "state": spaces.Box(-1.0, 1.0, (CAMERA_STATE,), dtype=np.float32),
            })
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)  # Table 4.1: 3 outputs

        self.scenario: Scenario | None = None
        self.npv_polygons = np.zeros((0, 4, 2))  # the episode's doors or obstacles (the renderer draws them)
        self._steps = 0
        self.trajectory: list[tuple[float, float, float, bool]] = []
        self.last_lidar = np.full(cfg.lidar.n_rays, cfg.lidar.range_m)

    # ----------------------------------------------------------------------------------------------- reset
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: open one lot and place the car in the corridor (garage), or draw start, target and
        the level's obstacles (obstacles). ``options``: ``target_index`` (garage: the open lot) and ``ego_pose``
        (x, y, yaw), for scripted tests."""
        super().reset(seed=seed)
        options = dict(options or {})
        self._begin_phase()
        cfg = self.config
        stage = cfg.phases[self._phase - 1]
        self._collision_penalty = stage.collision_penalty
        self._collision_terminal = stage.collision_terminal
        rng = self.np_random
        clearance = cfg.sim.spawn_clearance_m
        if self._garage:
            n_lots = len(self.geometry.slots)
            lot = options.get("target_index")
            if lot is None:
                lot = int(rng.integers(n_lots)) if stage.all_lots else cfg.garage.training_lot
            if not 0 <= int(lot) < n_lots:
                raise ParkingConfigError(f"target_index must be in [0, {n_lots - 1}], got {lot}")
            target = self.geometry.slots[int(lot)]
            closed = tuple(i for i in range(n_lots) if i != int(lot))
            polys = door_corners(self.geometry, cfg.garage, closed)
            pose = self._corridor_pose(rng, np.concatenate([self.geometry.walls, polys]), target, clearance)
            keys: tuple[int, ...] | None = closed
        else:
            sc = sample_obstacle_scene(cfg.obstacles, stage.n_obstacles, rng, cfg.vehicle, clearance)
            r = cfg.obstacles.target_radius_m
            target = Slot(0, sc.target[0], sc.target[1], 0.0, 2 * r, 2 * r)  # the target point's zone, for drawing
            polys, pose, keys = sc.obstacles, sc.ego_pose, None
        if "ego_pose" in options:
            pose = tuple(float(c) for c in options["ego_pose"])  # type: ignore[assignment]
        self.target = target
        self._tx, self._ty, self._tyaw = target.cx, target.cy, target.yaw
        self._tc, self._ts = math.cos(target.yaw), math.sin(target.yaw)
        self.scenario = Scenario(cfg.scene, target.index, keys or (), pose)
        self.npv_polygons = polys
        self.sim.set_npvs(polys, keys=keys)  # doors keyed by lot: built once, reused
        self.lidar.set_polygons(np.concatenate([self.geometry.walls, polys], axis=0))
        x, y, yaw = pose
        self.sim.place_ego(x, y, yaw)

        lid = self._start_episode(x, y, yaw)
        if self.camera is None:
            self.observer.reset((self._tx, self._ty, self._tyaw), None, lid, x, y, yaw, self.sim.velocity,
                                self.sim.yaw_rate)
        else:  # the image and the state values replace the lidar frames: none are written
            disc = None if self._garage else (target.cx, target.cy, cfg.obstacles.target_radius_m)
            lot = rect_corners(target.cx, target.cy, target.yaw, target.length, target.width) if self._garage else None
            self.camera.set_scene(np.concatenate([self.geometry.walls, polys]), lot, disc)
        self._scenario_info = {
            "n_npvs": len(polys),  # closed lots' doors (garage) or obstacles
            "start_distance_m": math.hypot(x - target.cx, y - target.cy),
            "start_clearance_m": self._clearance_in_range(lid),
        }
        info = {"phase": self._phase, "target_index": target.index, "target_xy": (target.cx, target.cy),
                **self._scenario_info}
        return self._observe(), info

    def _corridor_pose(self, rng: np.random.Generator, obstacles: np.ndarray, target: Slot,
                       clearance: float) -> tuple[float, float, float]:
        """§4.1.1: "the agent is set in a random position and orientation in the central corridor"."""
        x0, y0, x1, y1 = self.geometry.drivable[0]
        v = self.config.vehicle
        for _ in range(1000):
            x, y = float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1))
            yaw = float(rng.uniform(-math.pi, math.pi))
            ego = rect_corners(x, y, yaw, v.length_m + 2 * clearance, v.width_m + 2 * clearance)
            inside = bool(np.all((ego[:, 0] > 0) & (ego[:, 0] < self.geometry.width_m)))
            if inside and not polygons_overlap(ego, obstacles).any() and not ego_in_slot(x, y, yaw, target, v, 0.0):
                return x, y, yaw
        raise RuntimeError("no collision-free start found in the garage corridor")

    # ------------------------------------------------------------------------------------------------ step
    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One decision for ``decision_period`` physics ticks; reward Eq. (4.4) (module docstring)."""
        if self.scenario is None:
            raise RuntimeError("call reset() before step()")
        if self._episode_over:
            raise EpisodeOverError()
        a = check_action(self.action_space, action).tolist()  # (motor, steering, brake)
        motor = min(max(a[0], -1.0), 1.0)
        throttle, reverse = abs(motor), motor < 0.0  # §4.1.1: motor torque in [-400, 400] Nm, both directions
        steer = min(max(a[1], -1.0), 1.0)
        brake = min(max(a[2], 0.0), 1.0)
        if throttle > 0.0:
            if self._gear is not None and reverse != self._gear:
                self._gear_changes += 1  # Table 4.4's gear inversions: a change of the driven direction
            self._gear = reverse
        cfg = self.config
        sim = self.sim
        x0, y0, _ = sim.pose
        contact, _, reason, x, y, yaw = self._drive(throttle, steer, brake, reverse, x0, y0)

        rw = cfg.reward
        dx, dy = self._tx - x, self._ty - y
        d = abs(dx) + abs(dy) if rw.distance == "manhattan" else math.hypot(dx, dy)
        cos_theta = math.cos(wrap_angle(math.atan2(dy, dx) - yaw)) if d > 0 else 1.0
        r_distance = rw.c1 * rw.c2 * d * d  # Eq. (4.4)
        r_heading = rw.c1 * rw.c3 * (1.0 - cos_theta) / (d + 1.0)  # Eq. (4.4)
        dense = r_distance + r_heading
        if dense < rw.dense_min:  # §4.1.1: dense reward in [-2, 0]; both terms scaled alike
            k = rw.dense_min / dense
            r_distance, r_heading = r_distance * k, r_heading * k
        r_collision = -self._collision_penalty if contact and self._collision_penalty else 0.0
        if reason == "collision" and rw.charge_dense_after_crash:
            r_collision += (r_distance + r_heading) * (cfg.sim.max_episode_steps - self._steps)
        cos_align = abs(math.cos(yaw - self._tyaw))  # |car axis . lot axis|
        r_goal = rw.goal_reward if reason == "success" else 0.0
        r_align = rw.alignment_bonus * cos_align if reason == "success" and self._garage else 0.0
        slow = abs(sim.speed) < rw.low_speed_threshold_mps
        r_low = -rw.low_speed_penalty if slow and rw.low_speed_penalty and reason != "success" else 0.0
        reward = r_distance + r_heading + r_collision + r_goal + r_align + r_low

        terminated = reason is not None
        truncated = not terminated and self._steps >= cfg.sim.max_episode_steps
        if truncated:
            reason = "timeout"
        lid = self.lidar.scan(x, y, yaw)
        self.last_lidar = lid
        lid_min = float(lid.min())
        self._min_lidar = min(self._min_lidar, lid_min)
        if self.camera is None:
            self.observer.push(lid, x, y, yaw, sim.velocity, sim.yaw_rate)
        self.trajectory.append((x, y, yaw, reverse))
        # The angle between car and lot axes (garage only: the obstacles' target point has no axis, so their info
        # has no alignment keys and the metrics row reads NaN; a NaN in info would fail gymnasium's determinism check).
        align = {"alignment_error_deg": math.degrees(math.acos(min(cos_align, 1.0)))} if self._garage else {}
        info: dict[str, Any] = {
            "reward_components": {"distance": r_distance, "heading": r_heading, "collision": r_collision,
                                  "goal": r_goal, "alignment": r_align, "low_speed": r_low},
            "step_collision": contact,
            "distance_to_target_m": math.hypot(dx, dy),
            **align,
            "min_lidar_m": lid_min,
            "clearance_m": float((lid - self._outline).min()),
            "speed_mps": sim.speed,
            "reverse": reverse,
            "step_path_m": math.hypot(x - x0, y - y0),
            "phase": self._phase,
        }
        if terminated or truncated:
            assert reason is not None
            final = {**{f"final_{k}": v for k, v in align.items()}, "final_distance_m": math.hypot(dx, dy)}
            info.update(self._episode_summary(reason, final))  # no assist here: assist_brakes/steers stay 0
        self._episode_over = terminated or truncated
        return self._observe(), reward, terminated, truncated, info

    # ------------------------------------------------------------------------------------------ planning
    def planning_goal(self) -> GoalWindow:
        """Garage: the open lot, the whole car inside (no margin), nose-in or tail-in, backed by the outer wall;
        obstacles: the disc of ``obstacles.target_radius_m`` around the target point, any heading (``_arrival``)."""
        t, v = self.target, self.config.vehicle
        if self._garage:
            return GoalWindow(t.cx, t.cy, t.yaw, 0.5 * (t.length - v.length_m), 0.5 * (t.width - v.width_m),
                              (t.yaw, t.yaw + math.pi), backed=True)
        r = self.config.obstacles.target_radius_m
        return GoalWindow(t.cx, t.cy, 0.0, r, r, None, backed=False, round=True)

    def drive_action(self, throttle: float, steer: float, brake: float, reverse: bool) -> np.ndarray:
        """(motor, steering, brake): the motor signed by the gear (module docstring), brake -1 for off."""
        return np.array([-throttle if reverse else throttle, steer, brake if brake > 0 else -1.0], dtype=np.float32)

    # --------------------------------------------------------------------------------------------- helpers
    def _observe(self) -> Any:
        """The lidar frames (0: no assist, so never a held decision), or with the camera Table 4.1's image and
        Eq. (4.2)'s S_env in the camera's world frame: target - ego over the scene's size, the velocity over the
        top speed, the heading's and the target axis's cos/sin (the obstacles' target point has axis 0)."""
        if self.camera is None:
            return self.observer.observe(0)
        x, y, yaw = self.sim.pose
        (vx, vy), (size, v_max) = self.sim.velocity, self._state_scale
        state = np.array([(self._tx - x) / size, (self._ty - y) / size, vx / v_max, vy / v_max, math.cos(yaw),
                          math.sin(yaw), self._tc, self._ts], dtype=np.float32)
        v = self.config.vehicle
        return {"image": self.camera.frame(x, y, yaw, v.length_m, v.width_m), "state": np.clip(state, -1.0, 1.0)}

    def _arrival(self, x: float, y: float, yaw: float) -> tuple[bool, str | None]:
        """Garage: the whole car inside the open lot; obstacles: the centre within the target radius. Arriving
        is success (any alignment)."""
        if self._garage:
            arrived = ego_in_slot(x, y, yaw, self.target, self.config.vehicle, 0.0)
        else:
            arrived = math.hypot(x - self._tx, y - self._ty) <= self.config.obstacles.target_radius_m
        return arrived, "success" if arrived else None

    def _contacted_object(self) -> str:
        """``wall``, or the episode's boxes: a closed lot's ``door`` (garage) or an ``obstacle``."""
        if self.sim.contacted_npv() is None:
            return "wall"
        return "door" if self._garage else "obstacle"


__all__ = ["CAMERA", "CAMERA_STATE", "GARAGE_STAGES", "SCENE_NAMES", "SCENE_REWARD_COMPONENTS",
           "SCENE_SUCCESS_THRESHOLD", "SCENE_WINDOW", "Eq44RewardConfig", "SceneEnv", "SceneEnvConfig", "SceneStage",
           "check_scene_name", "obstacle_stages", "scene_config"]
