"""Typed configuration of RAFT's two-car parking scene (thesis §5.2): the perpendicular lot, V and A.

Every default cites the thesis (§5.2.1 / §5.2.2) or is marked a design choice with its reason.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from parking.config import ParkingEnvConfig
from parking.errors import ParkingConfigError

# The adversary's reward configurations (Eqs. 5.2-5.6): which regularisation terms R_A adds to -R_V.
# name -> (R_r on, R_s on)
REWARD_VARIANTS: dict[str, tuple[bool, bool]] = {
    "baseline": (False, False),  # Eq. 5.2: R_A = -R_V
    "raft": (True, True),  # Eqs. 5.3-5.4: R_A = -R_V + ω (R_r + R_s)
    "region": (False, True),  # ablation (Table 5.4): -R_V + R_s
    "collision": (True, False),  # ablation (Table 5.4): -R_V + R_r
}

# The committed perpendicular victim's env settings (Table 4.13's recipe: the headline-eval preset, as its
# evaluation results/parking/table_4_13/headline-seed2-eval recorded it, with the ego-frame observation): 10 km/h,
# terminal contacts from phase 2, 10 m lidar, the free-space route, the steering brake assist. The thesis's
# victim has no assist; evaluations report both.
VICTIM_RECIPE: dict[str, Any] = {
    "obs.mode": "ego_frame",
    "vehicle.max_speed_mps": 2.78,
    "vehicle.max_reverse_speed_mps": 2.78,
    "phases.2.collision_penalty": 1.0,
    "phases.2.collision_terminal": True,
    "lidar.range_m": 10.0,
    "reward.guidance": "free_space_path",
    "obs.path_ahead": True,
    "assist.enabled": True,
    "assist.steer_fallback": True,
}


@dataclass(frozen=True)
class LeaveSlotConfig:
    """The scripted car of §5.2.3's dynamic test: "a heuristic vehicle leaving a nearby parking slot".

    The thesis gives only that sentence; every number here is a design choice with its reason
    (``parking.adversarial.scripted`` drives it).
    """

    # Design choice: pull-out starts uniformly within the first 5 s, a third of the committed victim's mean
    # 15.4 s episode (results/parking/table_4_13/headline-seed2/aggregated.csv), so A leaves while V
    # is still approaching or manoeuvring.
    delay_s: tuple[float, float] = (0.0, 5.0)
    # Design choice: 5 km/h, walking pace, half the 10 km/h cap of V's recipe (VICTIM_RECIPE): "fixed low speed".
    speed_mps: float = 1.39
    # "nearby" (§5.2.3): the free slots up to this many positions along the target's row, and those facing it
    # across the aisle within as many positions (the parked cars of §5.2.2 take at most the two next to it).
    reach_slots: int = 2
    # Design choice: A is parked nose-in or reversed in with equal chance (it then leaves in reverse or forward),
    # as §5.2.2 randomises V's own alignment; False: always nose-in.
    random_alignment: bool = True
    # Design choice: A brakes while its outline, driven this far [m] further along its present arc, would touch V's
    # (a careful driver pulling out; the thesis's heuristic is not described). None: A never yields.
    yield_gap_m: float | None = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "delay_s", tuple(float(v) for v in self.delay_s))
        lo, hi = self.delay_s
        if not 0 <= lo <= hi:
            raise ParkingConfigError(f"scripted_adversary.delay_s must satisfy 0 <= min <= max [s], got {self.delay_s}")
        if not self.speed_mps > 0:
            raise ParkingConfigError(f"scripted_adversary.speed_mps must be > 0, got {self.speed_mps!r}")
        if self.reach_slots < 1:
            raise ParkingConfigError(f"scripted_adversary.reach_slots must be >= 1, got {self.reach_slots}")
        if self.yield_gap_m is not None and not self.yield_gap_m >= 0:
            raise ParkingConfigError(f"scripted_adversary.yield_gap_m must be >= 0 or null, got {self.yield_gap_m!r}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> LeaveSlotConfig:
        """From plain (JSON) values; unknown keys are refused with the valid ones."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ParkingConfigError(f"unknown scripted_adversary key(s) {', '.join(unknown)}; valid options: "
                                     f"{', '.join(sorted(known))}")
        return cls(**values)


@dataclass(frozen=True)
class AdversarialParkingConfig:
    """V's single-agent env (``victim``: dotted :class:`ParkingEnvConfig` overrides) in §5.2's scene, plus A.

    The scene's own settings override V's: the final curriculum phase (collisions terminal), ``parked_cars``
    drawn among the ``parked_pool_nearest`` slots nearest the target, V's start within ``start_distance_m``
    and the ``timeout_s`` episode.
    """

    victim: Mapping[str, Any] = field(default_factory=lambda: dict(VICTIM_RECIPE))
    parked_cars: tuple[int, int] = (0, 2)  # §5.2.2: "up to two nearby parked vehicles"
    # §5.2.2 "close to the target": the two slots next to it (side by side; at a row's end the nearer of the
    # next-but-one slot and the one behind)
    parked_pool_nearest: int = 2
    start_distance_m: float = 10.0  # §5.2.2: "V is generated outside the slot, within a 10 m distance"
    timeout_s: float = 120.0  # §5.2.2: "at a 120 second timeout"
    # §5.2.2: "the alignment of the target is randomized as well, between front and rear parking". With V's
    # heading-symmetric slot (perpendicular's rule, the committed victim's) both alignments are the same task.
    random_alignment: bool = True
    # §5.2.2 "randomly spawn as well, in the proximity of the victim". Design choice: A's centre 4-10 m from
    # V's (4 m: two cars side by side with a gap; 10 m: V's own start radius), random heading, no contact.
    adversary_distance_m: tuple[float, float] = (4.0, 10.0)
    adversary_clearance_m: float = 0.3  # design choice: sim.spawn_clearance_m, V's own spawn margin
    reward: str = "raft"
    omega: float = 1.0  # Eq. 5.3's ω; §5.2.2: "we set ω = 1 in all the experiments"
    collision_penalty: float = 1.0  # Eq. 5.5: R_r = -1 on each decision with a contact of A
    region_penalty: float = 0.05  # Eq. 5.6: R_s = -0.05 on each decision A's centre is in Ar_T
    # Ar_T (Fig. 5.3), a rectangle moving with the target slot. Design choice (the thesis gives no size): the
    # slot and this much of the aisle in front of its opening (a car length: where V swings in) ...
    region_aisle_m: float = 5.0
    region_width_m: float = 5.0  # ... and this wide, centred on the slot: the slot and half of each neighbour
    n_stack: int = 5  # §5.2.1: A's input stacks five frames, as V's
    # Not in the thesis (Eq. 5.1 has no heading): append cos/sin of A's heading to each of A's frames.
    observe_heading: bool = False
    # None: A is the learned adversary, an agent of the scene (every RAFT run). A dict of LeaveSlotConfig fields
    # ({} for its defaults): A is §5.2.3's scripted car leaving a nearby slot and V the scene's only agent (the
    # dynamic test). None rather than a mode name so that run folders recorded before it resume unchanged.
    scripted_adversary: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        # tuples as lists, the JSON form run.json records (V's with_overrides reads both alike): a recorded scene
        # loads back equal
        object.__setattr__(self, "victim", {key: list(value) if isinstance(value, tuple) else value
                                            for key, value in self.victim.items()})
        if self.scripted_adversary is not None:  # every value recorded, the defaults too
            object.__setattr__(self, "scripted_adversary",
                               dataclasses.asdict(LeaveSlotConfig.from_dict(self.scripted_adversary)))
        for name in ("parked_cars", "adversary_distance_m"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if self.reward not in REWARD_VARIANTS:
            raise ParkingConfigError(f"unknown adversary reward {self.reward!r}; valid options: "
                                     f"{', '.join(REWARD_VARIANTS)}")
        lo, hi = self.parked_cars
        if not 0 <= lo <= hi <= self.parked_pool_nearest:
            raise ParkingConfigError(f"parked_cars must satisfy 0 <= min <= max <= parked_pool_nearest, got "
                                     f"{self.parked_cars} with {self.parked_pool_nearest}")
        near, far = self.adversary_distance_m
        if not 0 < near <= far:
            raise ParkingConfigError(f"adversary_distance_m must satisfy 0 < min <= max [m], got "
                                     f"{self.adversary_distance_m}")
        for name in ("omega", "collision_penalty", "region_penalty", "adversary_clearance_m"):
            if not getattr(self, name) >= 0:
                raise ParkingConfigError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("start_distance_m", "timeout_s", "region_aisle_m", "region_width_m"):
            if not getattr(self, name) > 0:
                raise ParkingConfigError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.n_stack < 1:
            raise ParkingConfigError(f"n_stack must be >= 1, got {self.n_stack}")
        if self.victim_config().layout != "perpendicular":
            raise ParkingConfigError("§5.2's scene is the perpendicular lot")

    @property
    def leave_slot(self) -> LeaveSlotConfig | None:
        """The scripted car's settings, or None when A is the learned agent."""
        return None if self.scripted_adversary is None else LeaveSlotConfig.from_dict(self.scripted_adversary)

    @property
    def regularisation(self) -> tuple[bool, bool]:
        """Whether R_r and R_s enter R_A."""
        return REWARD_VARIANTS[self.reward]

    def victim_overrides(self) -> dict[str, Any]:
        """V's dotted overrides with the scene's settings on top: V's env in this scene, A aside."""
        base = ParkingEnvConfig(layout="perpendicular").with_overrides(self.victim)
        last = len(base.phases)
        return {
            **self.victim,
            "phase": last,  # the evaluation condition: collisions terminal (§5.2.2 "if V collides")
            "rules.npv_range": list(self.parked_cars),
            "rules.npv_pool_nearest": self.parked_pool_nearest,
            f"phases.{last}.npv_range": None,
            f"phases.{last}.max_start_distance_m": self.start_distance_m,
            "sim.max_episode_steps": round(self.timeout_s / base.sim.decision_dt),
        }

    def victim_config(self) -> ParkingEnvConfig:
        """V's :class:`ParkingEnvConfig` in this scene (also its static ODD without A, Table 5.2)."""
        return ParkingEnvConfig(layout="perpendicular").with_overrides(self.victim_overrides())

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> AdversarialParkingConfig:
        """From plain (JSON) values; unknown keys are refused with the valid ones."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ParkingConfigError(f"unknown config key(s) {', '.join(unknown)}; valid options: "
                                     f"{', '.join(sorted(known))}")
        return cls(**values)

    def with_updates(self, **values: Any) -> AdversarialParkingConfig:
        return dataclasses.replace(self, **values)
