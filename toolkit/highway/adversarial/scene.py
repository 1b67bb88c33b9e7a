"""The adversarial highway of §5.1: the victim V and learning adversaries A in one libsumo simulation.

Composed from the single-agent env's pieces (simulation, traffic, executor, observation, reward), so V is the
ch. 3 agent unchanged: the committed victim models act here as they do in :class:`~toolkit.highway.env.HighwayEnv`.
Each adversary is a second ego-type car driven by the low-level executor (Discrete 5, ``LowLevelAction``).

Rules (``AdversarialHighwayConfig``):

- Any collision of V or of an adversary ends the episode for every agent (§5.1 "an episode is terminated
  whenever a collision occurs"). NPV–NPV collisions do not, as in the single-agent env.
- "V overtakes A": V's front bumper passes A's front bumper along the loop coordinate, in any lane (A's lead
  ``wrap(s_A − s_V)`` goes from > 0 to ≤ 0 between two simulation steps). With ``end_on_overtake`` it ends the
  episode (any adversary's) and costs A ``rewards.overtaken``; without, it is only reported.
- A cut-in: an adversary's lane index becomes V's (its centre crosses into V's lane) while it is ahead of V
  with a bumper gap shorter than the gap V's ACC keeps (``ego.standstill_gap + ego.time_headway·v_V``), i.e.
  one V has to brake for. Its time-to-collision is gap / (v_V − v_A), inf when V is not closing.
"""

from __future__ import annotations

import copy
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import libsumo
import numpy as np
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from toolkit.highway.adversarial.config import AdversarialHighwayConfig
from toolkit.highway.adversarial.observation import AdversaryObservation
from toolkit.highway.adversarial.placement import place_adversaries
from toolkit.highway.adversarial.rewards import AdversaryReward
from toolkit.highway.env import LANE_WIDTH
from toolkit.highway.maneuvers import BehaviorExecutor, action_names
from toolkit.highway.observation import KinematicObservation, TrafficState, read_traffic
from toolkit.highway.rewards import HighwayReward
from toolkit.highway.simulation import EGO_ID, EGO_TYPE, NPV_TYPE, HighwaySimulation, SimulationError, fast
from toolkit.highway.traffic import Placement, draw_traffic
from toolkit.spaces import EpisodeOverError, check_action, check_agents

VICTIM = "victim"
ADVERSARY_COLOR = "tab:purple"  # Fig. 5.1: "the adversary in purple"
SCENARIO_KEYS = ("ego_s", "ego_lane", "ego_speed", "npvs", "adversaries")


def adversary_ids(n: int) -> list[str]:
    return [f"adversary_{k}" for k in range(n)]


@dataclass
class _Car:
    """A learning-controlled car: its SUMO id, executor and the state the executor needs between steps."""

    vid: str
    executor: BehaviorExecutor
    speed: float = 0.0
    lane: int = 0
    speeds: list[float] = field(default_factory=list)
    lanes: list[int] = field(default_factory=list)


@dataclass(frozen=True)
class SceneSnapshot:
    """What :meth:`AdversarialHighwayEnv.restore` needs to rewind to a decision (opaque to callers).

    ``sumo_state`` is libsumo's ``saveState`` file; it is None when a car was changing lanes at the snapshot,
    which SUMO 1.28's ``loadState`` does not continue (measured: the car snaps back to its lane's centre at the
    first step), and the restore re-simulates the episode from its seed and the joint actions instead.
    """

    decisions: int
    python_state: dict[str, Any]
    sumo_state: bytes | None
    episode: tuple[int, dict[str, Any]]
    actions: tuple[dict[str, int], ...]

    @property
    def kind(self) -> str:
        return "sumo" if self.sumo_state is not None else "replay"


class AdversarialHighwayEnv(ParallelEnv):
    """PettingZoo ParallelEnv: agents ``"victim"`` and ``"adversary_0"`` (… ``"adversary_1"``), 1 Hz decisions.

    ``reset(options=...)`` takes the single-agent env's scripted scenario (``ego_s``, ``ego_lane``,
    ``ego_speed``, ``npvs``: V is the ego) plus ``adversaries``: one ``{"offset": m ahead of V (front to front),
    "lane": i, "speed": m/s}`` per adversary.
    """

    metadata = {"name": "adversarial_highway_v0", "render_modes": ["rgb_array"], "render_fps": 1,
                "is_parallelizable": True}

    def __init__(
        self, config: AdversarialHighwayConfig | dict[str, Any] | None = None, render_mode: str | None = None
    ) -> None:
        if config is None:
            config = AdversarialHighwayConfig()
        elif isinstance(config, dict):
            config = AdversarialHighwayConfig.from_dict(config)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        base, adversary = config.base, config.adversary
        self.adversaries = adversary_ids(config.n_adversaries)
        self.possible_agents = [VICTIM, *self.adversaries]
        self.agents: list[str] = []
        self.sim = HighwaySimulation(base)
        self.cars = {VICTIM: _Car(EGO_ID, BehaviorExecutor(base))}
        self.cars.update({a: _Car(a, BehaviorExecutor(adversary, a)) for a in self.adversaries})
        self.victim_observer = KinematicObservation(base)
        self.action_labels = {VICTIM: action_names(base.actions)}
        self.action_labels.update({a: action_names(adversary.actions) for a in self.adversaries})
        n_victim = len(self.action_labels[VICTIM])
        self.adversary_observers = {a: AdversaryObservation(adversary, a, n_victim) for a in self.adversaries}
        self.victim_reward = HighwayReward(base)
        self.adversary_reward = AdversaryReward(config)
        victim_space = self.victim_observer.space
        if not base.observation.clip:
            victim_space = gym.spaces.Box(-np.inf, np.inf, victim_space.shape, np.float32)
        self._observation_spaces: dict[str, gym.spaces.Box] = {VICTIM: victim_space}
        self._observation_spaces.update({a: o.space for a, o in self.adversary_observers.items()})
        self._action_spaces = {a: gym.spaces.Discrete(len(self.action_labels[a])) for a in self.possible_agents}
        self._np_random: np.random.Generator | None = None
        self._np_random_seed: int | None = None
        self.traffic: TrafficState | None = None
        self._renderer = None
        self._state_dir: tempfile.TemporaryDirectory | None = None

    # --- PettingZoo API ------------------------------------------------------------------------------
    def observation_space(self, agent: str) -> gym.spaces.Box:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> gym.spaces.Discrete:
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None or self._np_random is None:
            self._np_random, self._np_random_seed = seeding.np_random(seed)
        episode_seed = int(self._np_random.integers(2**31 - 1))
        return self._start(episode_seed, dict(options or {}))

    def step(self, actions: dict[str, Any]):
        if self.traffic is None:
            raise RuntimeError("call reset() before step()")
        if not self.agents:
            raise EpisodeOverError()
        check_agents(actions, self.agents)
        chosen = {agent: check_action(self._action_spaces[agent], actions[agent]) for agent in self.agents}
        self._actions.append(chosen)
        cfg = self.config.base
        dt = cfg.step_length
        cars = list(self.cars.values())
        victim = self.cars[VICTIM]
        for agent, car in self.cars.items():
            car.executor.set_action(chosen[agent], self.time)
            car.speeds, car.lanes = [], []
        previous = {agent: (car.speed, car.lane) for agent, car in self.cars.items()}
        agent_vids = {car.vid: agent for agent, car in self.cars.items()}
        geometry = self.sim.geometry
        assert geometry is not None
        offsets, wrap = geometry.offsets, geometry.wrap
        step, colliding = self.sim.step, fast.simulation_getCollidingVehiclesIDList
        get_speed, get_lane = fast.vehicle_getSpeed, fast.vehicle_getLaneIndex
        road, lane_pos = fast.vehicle_getRoadID, fast.vehicle_getLanePosition
        acc_gap = cfg.ego.standstill_gap, cfg.ego.time_headway
        overtaken = dict.fromkeys(self.adversaries, False)
        cut_in_ttcs: dict[str, list[float]] = {a: [] for a in self.adversaries}
        crashed: set[str] = set()
        lane_before = {a: self.cars[a].lane for a in self.adversaries}
        for _ in range(cfg.substeps):
            now = self._sim_steps * dt
            for car in cars:
                car.executor.apply(now, car.speed, car.lane)
            step()
            self._sim_steps += 1
            try:
                for car in cars:
                    car.speed, car.lane = get_speed(car.vid), get_lane(car.vid)
                    car.speeds.append(car.speed)
                    car.lanes.append(car.lane)
                s_victim = offsets[road(EGO_ID)] + lane_pos(EGO_ID)
                for a in self.adversaries:
                    lead = wrap(offsets[road(a)] + lane_pos(a) - s_victim)
                    car = self.cars[a]
                    if self._lead[a] > 0 >= lead:
                        overtaken[a] = True
                    entered = car.lane != lane_before[a]
                    lane_before[a] = car.lane
                    if entered and car.lane == victim.lane and lead > 0:
                        gap = lead - self._lengths[a]
                        if gap < acc_gap[0] + acc_gap[1] * victim.speed:
                            closing = victim.speed - car.speed
                            cut_in_ttcs[a].append(gap / closing if closing > 0 else float("inf"))
                    self._lead[a] = lead
            except libsumo.TraCIException as exc:
                raise SimulationError(f"a learning car left the simulation at t={self.time:.1f}s: {exc}") from exc
            hit = colliding()
            if hit:
                crashed = {agent_vids[v] for v in hit if v in agent_vids}
                if crashed:
                    break
            if self.config.end_on_overtake and any(overtaken.values()):
                break
        partners = _collision_partners([self.cars[a].vid for a in crashed]) if crashed else {}
        self.time = self._sim_steps * dt
        self.decisions += 1
        self.traffic = read_traffic(geometry, LANE_WIDTH)

        infos: dict[str, dict[str, Any]] = {}
        rewards: dict[str, float] = {}
        victim_collided = VICTIM in crashed
        components = {
            "collision": -1.0 if victim_collided else 0.0,
            "right_lane": sum(map(self.victim_reward.right_lane, victim.lanes)) / len(victim.lanes),
            "high_speed": sum(map(self.victim_reward.high_speed, victim.speeds)) / len(victim.speeds),
        }
        rewards[VICTIM] = float(self.victim_reward.total(components))
        victim_partners = partners.get(EGO_ID, ())
        infos[VICTIM] = {
            **self._kinematics(VICTIM, previous[VICTIM], chosen[VICTIM], victim_collided, victim_partners),
            "reward_components": components,
            "adversary_collision": any(p in self.adversaries for p in victim_partners),
            "overtaken_adversaries": tuple(a for a in self.adversaries if overtaken[a]),
        }
        for a in self.adversaries:
            car = self.cars[a]
            a_partners = partners.get(car.vid, ())
            npv_collision = any(p not in agent_vids for p in a_partners)
            a_components = self.adversary_reward.components(components, npv_collision, overtaken[a])
            rewards[a] = float(self.adversary_reward.total(a_components))
            ttcs = cut_in_ttcs[a]
            infos[a] = {
                **self._kinematics(a, previous[a], chosen[a], a in crashed, a_partners),
                "reward_components": a_components,
                "npv_collision": npv_collision,
                "victim_collision": EGO_ID in a_partners,
                "victim_collided": victim_collided,  # with anyone: the phase-1 stop rule counts these
                "ahead_of_victim": bool(self._lead[a] > 0),
                "lead_m": float(self._lead[a]),
                "overtaken": overtaken[a],
                "cut_ins": len(ttcs),
                "cut_in_ttc": float(min(ttcs)) if ttcs else float("inf"),
            }
        terminated = bool(crashed) or (self.config.end_on_overtake and any(overtaken.values()))
        truncated = not terminated and self.decisions >= cfg.max_decisions
        self._previous_actions = dict(chosen)
        observations = self._observe(chosen[VICTIM])
        agents = list(self.agents)
        if terminated or truncated:
            self.agents = []
        return (
            observations,
            rewards,
            dict.fromkeys(agents, terminated),
            dict.fromkeys(agents, truncated),
            infos,
        )

    def render(self):
        if self.render_mode != "rgb_array" or self.traffic is None:
            return None
        if self._renderer is None:
            from toolkit.highway.render import BirdsEyeRenderer

            self._renderer = BirdsEyeRenderer(self.config.base, LANE_WIDTH)
        assert self.sim.geometry is not None
        return self._renderer.draw(self.traffic, self.sim.geometry, self.time,
                                   colors=dict.fromkeys(self.adversaries, ADVERSARY_COLOR))

    def close(self) -> None:
        self.sim.close()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._state_dir is not None:
            self._state_dir.cleanup()
            self._state_dir = None

    # --- rewinding -----------------------------------------------------------------------------------
    def snapshot(self) -> SceneSnapshot:
        """The scene at this decision, for :meth:`restore` (e.g. rewind 3 s before a collision and replay)."""
        if self.traffic is None:
            raise RuntimeError("call reset() before snapshot()")
        changing = np.any(self.traffic.vy != 0.0) or np.any(
            np.abs(self.traffic.d - self.traffic.lane * LANE_WIDTH) > 1e-9)
        sumo_state = None
        if not changing:
            path = self._state_path()
            libsumo.simulation.saveState(str(path))
            sumo_state = path.read_bytes()
        return SceneSnapshot(
            decisions=self.decisions, python_state=copy.deepcopy(self._python_state()), sumo_state=sumo_state,
            episode=copy.deepcopy(self._episode), actions=tuple(dict(a) for a in self._actions),
        )

    def restore(self, token: SceneSnapshot) -> dict[str, np.ndarray]:
        """Rewind to ``token`` (taken in this episode or an earlier one of this env); returns the observations."""
        if token.sumo_state is not None:
            path = self._state_path()
            path.write_bytes(token.sumo_state)
            try:
                libsumo.simulation.loadState(str(path))
            except libsumo.TraCIException as exc:
                raise SimulationError(f"SUMO failed to load a saved state: {exc}") from exc
            keep_right = str(self.config.base.traffic.npv_keep_right)
            for vid in fast.vehicle_getIDList():  # per-vehicle LC parameters are not in SUMO's saved state
                if vid.startswith("npv"):
                    libsumo.vehicle.setParameter(vid, "laneChangeModel.lcKeepRight", keep_right)
        else:
            seed, options = token.episode
            self._start(seed, copy.deepcopy(options))
            for actions in token.actions:
                self.step(actions)
        self._set_python_state(copy.deepcopy(token.python_state))
        self._episode = copy.deepcopy(token.episode)
        self._actions = [dict(a) for a in token.actions]
        for car in self.cars.values():
            car.executor.take_control()
        return dict(self._observations)

    # --- internals -----------------------------------------------------------------------------------
    def _start(self, episode_seed: int, options: dict[str, Any]):
        base = self.config.base
        self.sim.start(episode_seed)
        geometry = self.sim.geometry
        assert geometry is not None
        length = geometry.length
        rng = np.random.default_rng(episode_seed)
        victim, npvs = draw_traffic(base, rng, length)
        adversaries, npvs = place_adversaries(self.config, rng, victim, npvs, length)
        victim, npvs, adversaries, speeds = self._scenario(options, victim, npvs, adversaries, length)
        lane_speeds = base.traffic.lane_speeds
        keep_right = str(base.traffic.npv_keep_right)
        self.sim.add_vehicle(EGO_ID, EGO_TYPE, victim.s, victim.lane, speeds[VICTIM])
        for a, placement in zip(self.adversaries, adversaries, strict=True):
            self.sim.add_vehicle(a, EGO_TYPE, placement.s, placement.lane, speeds[a])
        for k, npv in enumerate(npvs):
            vid = f"npv{k}"
            limit = lane_speeds[npv.lane]  # SUMO applies a speed factor only after insertion (HighwayEnv.reset)
            self.sim.add_vehicle(vid, NPV_TYPE, npv.s, npv.lane, limit * min(npv.speed_factor, 1.0))
            libsumo.vehicle.setSpeedFactor(vid, npv.speed_factor)
            libsumo.vehicle.setParameter(vid, "laneChangeModel.lcKeepRight", keep_right)
        self.sim.step()  # inserts everyone at t = 0
        for agent, car in self.cars.items():
            car.executor.reset(speeds[agent])
            car.speed, car.lane = libsumo.vehicle.getSpeed(car.vid), libsumo.vehicle.getLaneIndex(car.vid)
        self._lengths = {a: libsumo.vehicle.getLength(a) for a in self.adversaries}
        warmup = 0 if "npvs" in options else round(base.traffic.warmup / base.step_length)
        for _ in range(warmup):  # as HighwayEnv: V on ACC, the adversaries cruising, while insertion settles
            for car in self.cars.values():
                car.executor.apply(0.0, car.speed, car.lane)
            self.sim.step()
            for car in self.cars.values():
                car.speed, car.lane = fast.vehicle_getSpeed(car.vid), fast.vehicle_getLaneIndex(car.vid)
        self._sim_steps = 0
        self.time = 0.0
        self.decisions = 0
        self._previous_actions: dict[str, int | None] = dict.fromkeys(self.possible_agents)
        self._episode = (episode_seed, copy.deepcopy(options))
        self._actions: list[dict[str, int]] = []
        self.agents = list(self.possible_agents)
        self.traffic = read_traffic(geometry, LANE_WIDTH)
        s = self.traffic.s
        self._lead = {a: float(geometry.wrap(s[self.traffic.index(a)] - s[self.traffic.ego]))
                      for a in self.adversaries}
        observations = self._observe(None)
        infos = {
            agent: {"seed": episode_seed, "npv_count": len(npvs), "lane_index": car.lane, "speed": car.speed}
            for agent, car in self.cars.items()
        }
        for a in self.adversaries:
            infos[a]["lead_m"] = self._lead[a]
        return observations, infos

    def _observe(self, victim_action: int | None) -> dict[str, np.ndarray]:
        geometry = self.sim.geometry
        assert geometry is not None and self.traffic is not None
        victim_obs = self.victim_observer.observe(self.traffic, geometry)
        obs = {VICTIM: victim_obs}
        for a, observer in self.adversary_observers.items():
            obs[a] = observer.observe(self.traffic, geometry, victim_obs, victim_action)
        self._observations = obs
        return dict(obs)

    def _kinematics(
        self, agent: str, previous: tuple[float, int], action: int, collided: bool, partners: tuple[str, ...]
    ) -> dict[str, Any]:
        """The single-agent env's per-step info keys (HighwayEnv.step), for one car."""
        car = self.cars[agent]
        dt = self.config.base.step_length
        speeds, lanes = car.speeds, car.lanes
        accels = tuple((v1 - v0) / dt for v0, v1 in zip((previous[0], *speeds[:-1]), speeds, strict=True))
        changes = np.diff([previous[1], *lanes])
        previous_action = self._previous_actions[agent]
        return {
            "time": self.time,
            "speed": car.speed,
            "speeds": tuple(speeds),
            "accelerations": accels,
            "lane_index": car.lane,
            "lane_changes_left": int(changes[changes > 0].sum()),
            "lane_changes_right": int(-changes[changes < 0].sum()),
            "maneuver": action,
            "maneuver_name": self.action_labels[agent][action],
            "decision_changed": previous_action is not None and action != previous_action,
            "distance": dt * sum(speeds),
            "collision": collided,
            "collided_with": partners[0] if partners else "",
        }

    def _scenario(
        self,
        options: dict[str, Any],
        victim: Placement,
        npvs: list[Placement],
        adversaries: list[Placement],
        length: float,
    ) -> tuple[Placement, list[Placement], list[Placement], dict[str, float]]:
        """``reset(options=...)``: HighwayEnv's scripted scenario for V and the NPVs, plus ``adversaries``."""
        unknown = sorted(set(options) - set(SCENARIO_KEYS))
        if unknown:  # warned, not refused: PettingZoo's API test resets with options={"options": 1}
            warnings.warn(f"ignoring unknown reset options {unknown}; known: {', '.join(SCENARIO_KEYS)}",
                          stacklevel=3)
        base = self.config.base
        lane_speeds = base.traffic.lane_speeds

        def lane_of(value: Any, name: str) -> int:
            lane = int(value)
            if not 0 <= lane < base.lanes:
                raise ValueError(f"{name} must be in [0, {base.lanes - 1}], got {lane}")
            return lane

        lane = lane_of(options.get("ego_lane", victim.lane), "ego_lane")
        victim = Placement(s=float(options.get("ego_s", victim.s)) % length, lane=lane, speed_factor=1.0)
        if "npvs" in options:
            npvs = []
            for v in options["npvs"]:
                npv_lane = lane_of(v["lane"], "npv lane")
                speed = float(v.get("speed", lane_speeds[npv_lane]))
                npvs.append(Placement(s=(victim.s + float(v["offset"])) % length, lane=npv_lane,
                                      speed_factor=speed / lane_speeds[npv_lane]))
        speeds = {VICTIM: float(options.get("ego_speed", base.ego.initial_speed or lane_speeds[victim.lane]))}
        scripted = options.get("adversaries")
        if scripted is not None:
            if len(scripted) != len(self.adversaries):
                raise ValueError(f"options['adversaries'] needs {len(self.adversaries)} entries, got {len(scripted)}")
            adversaries = [
                Placement(s=(victim.s + float(a["offset"])) % length, lane=lane_of(a["lane"], "adversary lane"),
                          speed_factor=1.0)
                for a in scripted
            ]
        for k, (a, placement) in enumerate(zip(self.adversaries, adversaries, strict=True)):
            default = base.ego.initial_speed or lane_speeds[placement.lane]
            speeds[a] = float(scripted[k].get("speed", default)) if scripted is not None else default
        return victim, npvs, adversaries, speeds

    def _python_state(self) -> dict[str, Any]:
        return {
            "cars": {a: (c.speed, c.lane, list(c.speeds), list(c.lanes), c.executor.snapshot())
                     for a, c in self.cars.items()},
            "sim_steps": self._sim_steps, "time": self.time, "decisions": self.decisions,
            "previous_actions": dict(self._previous_actions), "lead": dict(self._lead), "agents": list(self.agents),
            "traffic": self.traffic, "observations": self._observations,
        }

    def _set_python_state(self, state: dict[str, Any]) -> None:
        for agent, (speed, lane, speeds, lanes, executor) in state["cars"].items():
            car = self.cars[agent]
            car.speed, car.lane, car.speeds, car.lanes = speed, lane, speeds, lanes
            car.executor.restore(executor)
        self._sim_steps, self.time, self.decisions = state["sim_steps"], state["time"], state["decisions"]
        self._previous_actions, self._lead, self.agents = state["previous_actions"], state["lead"], state["agents"]
        self.traffic, self._observations = state["traffic"], state["observations"]

    def _state_path(self) -> Path:
        if self._state_dir is None:
            self._state_dir = tempfile.TemporaryDirectory(prefix="adversarial-highway-")
        return Path(self._state_dir.name) / "state.xml"


def _collision_partners(vids: list[str]) -> dict[str, tuple[str, ...]]:
    """Each given car's partners in this simulation step's collisions (SUMO's collider/victim pairs)."""
    partners: dict[str, list[str]] = {v: [] for v in vids}
    for c in libsumo.simulation.getCollisions():
        for me, other in ((c.collider, c.victim), (c.victim, c.collider)):
            if me in partners and other not in partners[me]:
                partners[me].append(other)
    return {v: tuple(p) for v, p in partners.items()}


def parallel_env(config: AdversarialHighwayConfig | dict[str, Any] | None = None,
                 render_mode: str | None = None) -> AdversarialHighwayEnv:
    """PettingZoo's module convention (``<env module>.parallel_env(...)``)."""
    return AdversarialHighwayEnv(config, render_mode=render_mode)
