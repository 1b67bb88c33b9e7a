"""RAFT's scene (thesis §5.2, Fig. 5.3): the victim V and the adversary A in the perpendicular lot.

A PettingZoo ParallelEnv composed from the single-agent env: V is :class:`~parking.adversarial.victim.
VictimParkingEnv`, i.e. ``ParkingEnv`` itself on a two-car simulator, so V's observation, action, reward R_V,
termination and info are the single-agent env's (the committed perpendicular agents act unchanged). A is a
second car with V's vehicle, dynamics and action space Box(-1, 1, (4,)) = (throttle, steering, brake,
reverse), read as ``ParkingEnv`` reads V's (pedals ``max(a, 0)``; no brake assist for A).

Rules (``AdversarialParkingConfig``):

- Each episode: a random target slot, 0-2 cars parked in the slots next to it, the target's alignment drawn
  between forward and reverse, V outside the slot within 10 m of it with a random heading (the single-agent
  env's spawn in the scene's settings), A within ``adversary_distance_m`` of V, heading random, clear of
  everything by ``adversary_clearance_m``, its centre in the drivable aisles and off the target slot.
- The episode ends for both when V reaches the target (success), when V touches anything (a wall, a parked car
  or A), or at the 120 s timeout (truncation). A's own contacts do not end it: A is penalised (R_r) and counted.
- A's reward (``parking.adversarial.rewards``): -R_V, plus ω·R_r on each decision with a contact of A and
  ω·R_s on each decision A's centre is in Ar_T, as the variant has them; each term in
  ``info["reward_components"]``.

Scripted mode (``scripted_adversary`` set: §5.2.3's dynamic test): A is the car of
``parking.adversarial.scripted`` leaving a slot near the target, V the scene's only agent (``possible_agents``
is ``["victim"]``); A's reward and info are computed as above and dropped; V's info adds ``adversary_phase``.

A's info each decision: ``collision`` (any contact during it), ``collision_environment`` (a wall or parked car,
E), ``collision_victim``, ``new_collision_environment`` / ``new_collision_victim`` (a contact that was not
there the decision before: one collision, as Table 5.4 counts them), ``collided_with``, ``in_region``,
``distance_to_victim_m``, ``speed_mps``, ``reverse``, ``time``; at the episode's end also ``victim_success``,
``victim_collision``, ``victim_timeout`` and ``hit_victim`` (A and V touched during the episode). V's info is
``ParkingEnv``'s plus ``time`` and ``adversary_collision`` (V touched A during the decision).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv

from parking.adversarial.config import AdversarialParkingConfig
from parking.adversarial.observation import AdversaryObservation
from parking.adversarial.rewards import AdversaryReward, TargetRegion
from parking.adversarial.scripted import SCRIPT_OPTIONS, LeaveSlotDriver
from parking.adversarial.victim import VictimParkingEnv
from parking.geometry import polygons_overlap, rect_corners
from parking.layouts import adjacent_slots
from parking.render import render_frame
from toolkit.spaces import EpisodeOverError, check_action, check_agents

VICTIM = "victim"
ADVERSARY = "adversary_0"
ALIGNMENTS = ("forward", "reverse")
VICTIM_OPTIONS = ("target_index", "n_npvs", "npv_slots", "ego_pose", "ego_speed")  # ParkingEnv.reset's
SCENE_OPTIONS = ("adversary_pose", "adversary_speed", "target_alignment")
ADVERSARY_COLOR = (245, 140, 20)  # Fig. 5.3: "adversarial agent (orange)"
REGION_COLOR = (40, 190, 90)  # Fig. 5.3: "the green rectangle is Ar_tgt"
_SCENE_STREAM = 0x5EED  # A's draws: a stream apart from V's env (seeded with the same episode seed)
_MAX_SPAWN_TRIES = 1000


class AdversarialParkingEnv(ParallelEnv):
    """PettingZoo ParallelEnv: agents ``"victim"`` and ``"adversary_0"``, 5 Hz decisions (§4.2.2).

    ``reset(options=...)`` takes ``ParkingEnv.reset``'s scripted scenario (``target_index``, ``n_npvs``,
    ``npv_slots``, ``ego_pose``, ``ego_speed``: V is the ego) plus ``adversary_pose`` (x, y, yaw),
    ``adversary_speed`` and ``target_alignment`` ("forward" or "reverse"). A seeded reset gives V the lot,
    target and start ``ParkingEnv`` gives for that seed in the same settings.
    """

    metadata = {"name": "adversarial_parking_v0", "render_modes": ["rgb_array"], "render_fps": 5,
                "is_parallelizable": True}

    def __init__(self, config: AdversarialParkingConfig | dict[str, Any] | None = None,
                 render_mode: str | None = None) -> None:
        if config is None:
            config = AdversarialParkingConfig()
        elif not isinstance(config, AdversarialParkingConfig):
            config = AdversarialParkingConfig.from_dict(config)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        self.victim_env = VictimParkingEnv(config.victim_config())
        self.sim = self.victim_env.sim
        self.sim.on_place_ego = self._spawn_adversary
        self.geometry = self.victim_env.geometry
        self.vehicle = self.victim_env.config.vehicle
        self.region = TargetRegion(config)
        self.adversary_reward = AdversaryReward(config)
        self.observer = AdversaryObservation(config, self.victim_env.config, self.geometry)
        leave = config.leave_slot
        self.script = None if leave is None else LeaveSlotDriver(
            leave, self.geometry, self.vehicle, self.victim_env.config.sim.decision_dt, config.adversary_clearance_m)
        self.possible_agents = [VICTIM] if self.script is not None else [VICTIM, ADVERSARY]
        self.agents: list[str] = []
        self._observation_spaces = {VICTIM: self.victim_env.observation_space, ADVERSARY: self.observer.space}
        self._action_spaces = {VICTIM: self.victim_env.action_space,
                               ADVERSARY: gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)}
        self._decision_dt = self.victim_env.config.sim.decision_dt
        self._rng: np.random.Generator | None = None
        self._options: dict[str, Any] = {}
        self._started = False

    # --- PettingZoo API ------------------------------------------------------------------------------
    def observation_space(self, agent: str) -> gym.spaces.Box:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> gym.spaces.Box:
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(None if seed is None else (int(seed), _SCENE_STREAM))
        options = dict(options or {})
        known = VICTIM_OPTIONS + SCENE_OPTIONS + (SCRIPT_OPTIONS if self.script is not None else ())
        unknown = sorted(set(options) - set(known))
        if unknown:  # warned, not refused: PettingZoo's API test resets with options={"options": 1}
            warnings.warn(f"ignoring unknown reset options {unknown}; known: {', '.join(known)}", stacklevel=2)
        alignment = options.get("target_alignment")
        if alignment is None:
            alignment = ALIGNMENTS[int(self._rng.integers(2))] if self.config.random_alignment else "forward"
        if alignment not in ALIGNMENTS:
            raise ValueError(f"target_alignment must be one of {ALIGNMENTS}, got {alignment!r}")
        self.alignment = alignment
        self._options = options
        victim_options = {k: options[k] for k in VICTIM_OPTIONS if k in options}
        if alignment == "reverse":
            victim_options["target_reversed"] = True
        victim_obs, victim_info = self.victim_env.reset(seed=seed, options=victim_options or None)
        # A was spawned during that reset (TwoCarSim.on_place_ego), before V's first lidar frame.
        self.region.place(self.victim_env.target)
        self.decisions = 0
        self._touching = (False, False)  # A touched (E, V) during the previous decision
        self._hit_victim = False
        self._velocity = self.sim.other.velocity
        self.agents = list(self.possible_agents)
        self._started = True
        x, y, _ = pose = self.sim.other.pose
        adversary_obs = self.observer.reset(self._target(), self.sim.pose[:2], pose, self.sim.other.speed, (0.0, 0.0),
                                            self.sim.other.yaw_rate)
        infos = {
            VICTIM: {**victim_info, "target_alignment": alignment, "time": 0.0, **self._script_info()},
            ADVERSARY: {"adversary_pose": pose, "distance_to_victim_m": self._distance_to_victim(),
                        "in_region": self.region.contains(x, y), "target_alignment": alignment, "time": 0.0},
        }
        return self._mine({VICTIM: victim_obs, ADVERSARY: adversary_obs}), self._mine(infos)

    def step(self, actions: dict[str, Any]):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if not self.agents:
            raise EpisodeOverError()
        check_agents(actions, self.agents)
        victim_action = check_action(self._action_spaces[VICTIM], actions[VICTIM])
        if self.script is not None:  # A's action from the script, at the state V decides in
            a = self.script.action(self.sim.other.pose, self.sim.other.speed, self.sim.ego.corners(),
                                   self.decisions * self._decision_dt).tolist()
        else:
            a = check_action(self._action_spaces[ADVERSARY], actions[ADVERSARY]).tolist()
        reverse = a[3] > 0.0  # read as ParkingEnv reads V's action
        self.sim.set_other_command(min(max(a[0], 0.0), 1.0), min(max(a[1], -1.0), 1.0), min(max(a[2], 0.0), 1.0),
                                   reverse)
        self.sim.begin_decision()
        victim_obs, victim_reward, terminated, truncated, victim_info = self.victim_env.step(victim_action)
        self.decisions += 1
        time = self.decisions * self._decision_dt

        sim = self.sim
        x, y, yaw = pose = sim.other.pose
        vx, vy = sim.other.velocity
        ax, ay = (vx - self._velocity[0]) / self._decision_dt, (vy - self._velocity[1]) / self._decision_dt
        self._velocity = (vx, vy)
        c, s = math.cos(yaw), math.sin(yaw)
        accel = (c * ax + s * ay, -s * ax + c * ay)
        hit_environment, hit_victim = sim.other_hit_environment, sim.other_hit_victim
        new_environment, new_victim = hit_environment and not self._touching[0], hit_victim and not self._touching[1]
        self._touching = (hit_environment, hit_victim)
        self._hit_victim |= hit_victim
        in_region = self.region.contains(x, y)
        components = self.adversary_reward.components(victim_reward, hit_environment or hit_victim, in_region)
        adversary_obs = self.observer.push(self._target(), sim.pose[:2], pose, sim.other.speed, accel,
                                           sim.other.yaw_rate)
        adversary_info: dict[str, Any] = {
            "reward_components": components,
            "collision": hit_environment or hit_victim,
            "collision_environment": hit_environment,
            "collision_victim": hit_victim,
            "new_collision_environment": new_environment,
            "new_collision_victim": new_victim,
            "collided_with": self._collided_with(hit_environment, hit_victim),
            "in_region": in_region,
            "distance_to_victim_m": self._distance_to_victim(),
            "speed_mps": sim.other.speed,
            "reverse": reverse,
            "time": time,
        }
        victim_info = {**victim_info, "time": time, "adversary_collision": hit_victim, **self._script_info()}
        if terminated or truncated:
            reason = victim_info["termination_reason"]
            adversary_info.update({
                "victim_success": reason == "success", "victim_collision": bool(victim_info["collision"]),
                "victim_timeout": reason == "timeout", "victim_termination_reason": reason,
                "hit_victim": self._hit_victim, "episode_length": self.decisions,
            })
        agents = list(self.agents)
        if terminated or truncated:
            self.agents = []
        return (
            self._mine({VICTIM: victim_obs, ADVERSARY: adversary_obs}),
            self._mine({VICTIM: float(victim_reward), ADVERSARY: float(self.adversary_reward.total(components))}),
            dict.fromkeys(agents, bool(terminated)),
            dict.fromkeys(agents, bool(truncated)),
            self._mine({VICTIM: victim_info, ADVERSARY: adversary_info}),
        )

    def render(self):
        if self.render_mode != "rgb_array" or not self._started:
            return None
        return render_frame(self.victim_env, overlays=[(REGION_COLOR, self.region.corners, 2),
                                                       (ADVERSARY_COLOR, self.sim.other.corners(), 0)])

    def close(self) -> None:
        self.victim_env.close()

    # --- internals -----------------------------------------------------------------------------------
    def _mine(self, values: dict[str, Any]) -> dict[str, Any]:
        """Only the scene's agents' entries (the scripted A is no agent)."""
        return {agent: values[agent] for agent in self.possible_agents}

    def _script_info(self) -> dict[str, Any]:
        return {} if self.script is None else {"adversary_phase": self.script.phase}

    def _target(self) -> tuple[float, float]:
        t = self.victim_env.target
        return t.cx, t.cy

    def _distance_to_victim(self) -> float:
        (x, y, _), (vx, vy, _) = self.sim.other.pose, self.sim.pose
        return math.hypot(x - vx, y - vy)

    def _collided_with(self, hit_environment: bool, hit_victim: bool) -> str:
        if hit_victim:
            return VICTIM
        if not hit_environment:
            return ""
        npv = self.sim.contacted_npv(self.sim.other)
        if npv is None:
            return "wall"
        return "adjacent_car" if npv in adjacent_slots("perpendicular", self.victim_env.scenario.target_index) \
            else "parked_car"

    def _spawn_adversary(self) -> None:
        """A's start (called by the sim right after V's is placed, during V's reset); see the module docstring."""
        options = self._options
        if self.script is not None:  # parked in a slot near the target (parking.adversarial.scripted)
            env = self.victim_env
            x, y, yaw = self.script.plan(self._rng, env.scenario.target_index, tuple(env.scenario.npv_slots),
                                         self.sim.ego.corners(), options)
            self.sim.place_other(x, y, yaw, 0.0)
            return
        speed = float(options.get("adversary_speed", 0.0))
        if "adversary_pose" in options:
            x, y, yaw = (float(v) for v in options["adversary_pose"])
            self.sim.place_other(x, y, yaw, speed)
            return
        env, cfg, rng = self.victim_env, self.config, self._rng
        vehicle = self.vehicle
        vx, vy, vyaw = self.sim.pose
        target = self.geometry.slots[env.scenario.target_index]
        obstacles = np.concatenate([self.geometry.walls, env.npv_polygons,
                                    rect_corners(vx, vy, vyaw, vehicle.length_m, vehicle.width_m)[None],
                                    target.corners[None]])
        near, far = cfg.adversary_distance_m
        grow = 2 * cfg.adversary_clearance_m
        for _ in range(_MAX_SPAWN_TRIES):
            r = math.sqrt(float(rng.uniform(near * near, far * far)))  # uniform over the annulus
            angle, yaw = float(rng.uniform(-math.pi, math.pi)), float(rng.uniform(-math.pi, math.pi))
            x, y = vx + r * math.cos(angle), vy + r * math.sin(angle)
            if not any(x0 <= x <= x1 and y0 <= y <= y1 for x0, y0, x1, y1 in self.geometry.drivable):
                continue
            footprint = rect_corners(x, y, yaw, vehicle.length_m + grow, vehicle.width_m + grow)
            if not polygons_overlap(footprint, obstacles).any():
                self.sim.place_other(x, y, yaw, speed)
                return
        raise RuntimeError(f"no collision-free adversary spawn near the victim in {_MAX_SPAWN_TRIES} tries")


def parallel_env(config: AdversarialParkingConfig | dict[str, Any] | None = None,
                 render_mode: str | None = None) -> AdversarialParkingEnv:
    """PettingZoo's module convention (``<env module>.parallel_env(...)``)."""
    return AdversarialParkingEnv(config, render_mode=render_mode)
