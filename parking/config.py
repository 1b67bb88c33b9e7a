"""Typed configuration of the parking simulator and environments.

Every default cites where it comes from: the thesis (section / table), a vehicle data sheet, the measured
pymunk facts (``shared/notes/pymunk-facts.md`` beside the repository), or "design choice" where the thesis gives
no number and we had to pick one (the reason is then stated next to it). The car's data sheet
(``VehicleConfig``, ``parking.vehicle``) and a lot's rules (``LayoutRules``, ``parking.layouts``) live with what
they describe, since the lots need the one and define the other; both are importable from here too.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from parking.errors import ParkingConfigError
from parking.layouts import LAYOUT_NAMES as LAYOUT_NAMES  # re-exported: the registry's names, importable here
from parking.layouts import LAYOUTS, LayoutRules
from parking.layouts import layout as lookup_layout
from parking.vehicle import VehicleConfig
from toolkit.config_values import updated

OBSERVATION_MODES: tuple[str, ...] = ("thesis", "ego_frame")


@dataclass(frozen=True)
class SimConfig:
    """Time stepping and physics."""

    physics_hz: float = 20.0  # §4.2.2: "CARLA environment update rate of 20 Hz"
    decision_period: int = 4  # §4.2.2: "network update rate of 5 Hz (decision period of 4)"
    max_episode_steps: int = 240  # §4.2.1: timeout after 240 steps (decisions)
    collision_slop_m: float = 0.01  # pymunk-facts.md: default 0.1 is for pixels; 0.01 -> 1.5 cm overlap
    spawn_clearance_m: float = 0.3  # design choice: no spawn within 30 cm of a car or wall

    @property
    def dt(self) -> float:
        """Physics tick [s]."""
        return 1.0 / self.physics_hz

    @property
    def decision_dt(self) -> float:
        """Time between two agent decisions [s]."""
        return self.decision_period / self.physics_hz

    def validate(self) -> None:
        """Refuse values that break the no-tunnelling guarantee or the episode logic."""
        if self.physics_hz < 20.0:
            raise ParkingConfigError(f"sim.physics_hz must be >= 20 (tunnelling bound), got {self.physics_hz}")
        if self.decision_period < 1 or self.max_episode_steps < 1:
            raise ParkingConfigError("sim.decision_period and sim.max_episode_steps must be >= 1")
        if not 0 < self.collision_slop_m < 0.1:
            raise ParkingConfigError(f"sim.collision_slop_m must be in (0, 0.1) m, got {self.collision_slop_m}")
        if self.spawn_clearance_m < 0:
            raise ParkingConfigError("sim.spawn_clearance_m must be >= 0")


@dataclass(frozen=True)
class LidarConfig:
    """360° planar lidar at the vehicle centre (§4.2.1: 'placed in the center of the vehicle')."""

    n_rays: int = 61  # Table 4.12: 61 lidar values (use 36 = 10° resolution for the Unity study, §4.1)
    range_m: float = 5.0  # §4.1: 5 m radius, kept for CARLA (the brief's 5 m range)

    def validate(self) -> None:
        """Refuse an empty or range-less lidar."""
        if self.n_rays < 1:
            raise ParkingConfigError(f"lidar.n_rays must be >= 1, got {self.n_rays}")
        if not self.range_m > 0:
            raise ParkingConfigError(f"lidar.range_m must be > 0, got {self.range_m}")


@dataclass(frozen=True)
class ObservationConfig:
    """Observation vector (Table 4.12) and its alternative."""

    # "thesis": Table 4.12 - lidar, target distance x/y, speed x/y, acceleration x/y (world frame), yaw rate.
    # "ego_frame": the target pose in the ego frame (x, y, axis cos/sin) plus ego-frame speed/acceleration,
    # which gives the agent its heading relative to the slot (the thesis vector has no heading at all).
    mode: Literal["thesis", "ego_frame"] = "thesis"
    n_stack: int = 5  # Table 4.12: 340 = 5 stacked inputs (§4.2.1: last four stacked on the current one)
    # Not in the thesis: append the ego's pose in the lot (x, y about the lot centre / half size, heading
    # cos/sin) to each frame, as a localized valet-parking car knows it; with it the policy can learn the
    # fixed lot's aisles, which the 5 m lidar cannot see (parking rows are paint).
    lot_pose: bool = False
    # Not in the thesis, 0 = off: append the target offset (x, y, in the frame of ``mode``) once more, divided
    # by this many metres and clipped to [-1, 1]. Scaled by the 50 m lot, the ±0.30 m lengthwise tolerance of
    # success (a 4.90 m car in a 5 m slot, plus rules.slot_margin_m) is ±0.006 of the input; this channel
    # resolves it 50/near_target_m times finer.
    near_target_m: float = 0.0
    # Not in the thesis: append the route, as a parking assistant's map would give it: the point
    # reward.guidance_lookahead_m ahead on the shortest free-space path (parking.guidance), in the frame of
    # ``mode`` over that lookahead plus a cell, and the path's length over the lot size (+3 per frame).
    path_ahead: bool = False
    # Not in the thesis, needs assist.enabled: append, once after the stacked frames, whether the brake assist
    # held the last decision and for how many decisions in a row, over ``assist_hold_scale`` and clipped to 1.
    # Held, the car stands still and every frame repeats, so without it the deterministic policy repeats the
    # braked action to the timeout (measured: 6 of the 88.8% agent's timeouts froze so from decision 30-88).
    assist_hold: bool = False
    assist_hold_scale: int = 25  # decisions: 5 s at the 5 Hz decision rate (§4.2.2)

    def validate(self) -> None:
        """Refuse an unknown mode or an impossible size."""
        if self.mode not in OBSERVATION_MODES:
            raise ParkingConfigError(
                f"unknown observation mode {self.mode!r}; valid options: {', '.join(OBSERVATION_MODES)}"
            )
        if self.n_stack < 1:
            raise ParkingConfigError(f"obs.n_stack must be >= 1, got {self.n_stack}")
        if self.near_target_m < 0:
            raise ParkingConfigError(f"obs.near_target_m must be >= 0 m (0: off), got {self.near_target_m}")
        if self.assist_hold_scale < 1:
            raise ParkingConfigError(f"obs.assist_hold_scale must be >= 1 decision, got {self.assist_hold_scale}")


@dataclass(frozen=True)
class RewardConfig:
    """Reward function of Table 4.11 (+ the parallel-parking terms of §4.3.1)."""

    distance_weight: float = 0.1  # Table 4.11: distance in [-0.1, 0], dense
    heading_weight: float = 0.1  # Table 4.11: heading in [-0.1, 0], dense
    goal_reward: float = 15.0  # Table 4.11: goal in [0, 15], sparse
    alignment_reward: float = 10.0  # Table 4.11: alignment in [0, 10], sparse
    # Design choice: Table 4.11 gives the range, not the shape. Linear from 10 at 0° to 0 at this error; 15°
    # is just above the largest error at which the car still fits the slot (13.6°), so the whole range is used.
    alignment_zero_error_deg: float = 15.0
    # The distance term is -weight * min(d / scale, 1); None = the layout's diagonal (design choice: the
    # largest possible distance maps to the bottom of the thesis range).
    distance_scale_m: float | None = None
    # Design choice: the EV-target angle is undefined on the target; below this distance the term is 0.
    heading_min_distance_m: float = 0.5
    # False = thesis (angle to the forward vector). True = angle to the nearer of forward/backward, so
    # approaching the slot in reverse is not penalised (useful for parallel reverse parking).
    heading_symmetric: bool = False
    far_side_penalty: float = 1.0  # §4.3.1 "negative sparse contribution", sized like a collision, [-1, 0]
    forward_pass_weight: float = 0.1  # §4.3.1 "positive, dense contribution", sized like the dense terms
    # False = thesis. With per-step penalties and a -1 terminal collision, crashing early is the cheapest
    # way out of a long approach: measured at 8M steps, 55% of the ego-frame agent's collisions were > 20 m
    # from the target after 12 m of driving. True charges the crash step's distance + heading penalty for
    # every remaining decision on a terminal collision or far-side exit, so ending early never pays.
    charge_dense_after_failure: bool = False
    # Not in the thesis (0 = Table 4.11). A dense penalty in [-clearance_weight, 0] growing linearly as the
    # gap between the ego's outline and the nearest lidar hit falls below clearance_margin_m: at 8-10M steps
    # the 10 km/h agent's failures were all collisions, half within 4 s of the start, clipping a parked car
    # with a corner (parking/README.md), and the only signal before a contact was the contact itself.
    clearance_weight: float = 0.0
    # Design choice: two decisions at the 10 km/h limit (2 x 0.2 s x 2.78 m/s = 1.1 m), so the penalty starts
    # before the last decision that can still avoid a contact. A car centred in a 2.5 m slot beside a parked
    # NPV has 2.5 - 1.93 = 0.57 m to it (§4.2.1 slot, Audi e-tron width): ~0.04 x weight per decision in the slot.
    clearance_margin_m: float = 1.0
    # What the distance and heading terms measure. "line_of_sight" = Table 4.11: the straight line to the
    # target. "free_space_path" (not in the thesis): the shortest path through cells with half the car's
    # width of clearance, and the bearing to a point guidance_lookahead_m ahead on it (parking.guidance).
    guidance: Literal["line_of_sight", "free_space_path"] = "line_of_sight"
    guidance_resolution_m: float = 0.5  # design choice: ~5 ms per episode; a free cell still fits a 2.5 m slot
    guidance_lookahead_m: float = 2.0  # design choice: under half the car's 5.3 m turning radius
    # Not in the thesis, 0 = off: the route's cost per metre through a cell with less than
    # guidance_narrow_margin_m to spare beyond half the car's width rises to 1 + this weight (parking.guidance),
    # so it crosses a row through a one-slot gap (0.57 m to spare at its centre line: 2 slots of 2.5 m minus the
    # 1.93 m car, halved, minus its half width) only where going round is far longer (weight 20: 15 m through
    # a gap cost 108 m against a 51 m detour, parking/README.md).
    guidance_narrow_weight: float = 0.0
    guidance_narrow_margin_m: float = 1.0  # design choice: the clearance_margin_m of the clearance term

    def validate(self) -> None:
        """Refuse negative magnitudes (signs are applied by the env)."""
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not isinstance(v, bool) and v < 0:
                raise ParkingConfigError(f"reward.{f.name} must be >= 0, got {v}")
        if self.alignment_zero_error_deg <= 0:
            raise ParkingConfigError("reward.alignment_zero_error_deg must be > 0")
        if self.clearance_margin_m <= 0:
            raise ParkingConfigError("reward.clearance_margin_m must be > 0")
        if self.guidance not in ("line_of_sight", "free_space_path"):
            raise ParkingConfigError(
                f"reward.guidance must be 'line_of_sight' or 'free_space_path', got {self.guidance!r}")
        if self.guidance_resolution_m <= 0 or self.guidance_lookahead_m <= 0 or self.guidance_narrow_margin_m <= 0:
            raise ParkingConfigError("reward.guidance_resolution_m, reward.guidance_lookahead_m and "
                                     "reward.guidance_narrow_margin_m must be > 0")


@dataclass(frozen=True)
class BrakeAssistConfig:
    """Not in the thesis: the automatic emergency braking of a parking assistant (``parking.brake_assist``).

    Before each decision the commanded motion is predicted by the bicycle model for the decision and then
    under full braking to rest; if the ego's outline grown by ``margin_m`` would touch a wall or parked car
    it does not already touch, the decision's throttle is cut and the brake applied (steering and gear are
    the agent's; with ``steer_fallback`` another steering is tried first). Off by default: the thesis's agent
    drives unassisted.
    """

    enabled: bool = False
    # Design choice: under half of the 0.28 m a 1.93 m car has on each side in a 2.5 m slot (§4.2.1), so a
    # straight entry into a slot between two parked cars is never braked.
    margin_m: float = 0.1
    # Reward "assist" per braked decision, applied as -penalty (0 = none). 0.1 is the thesis's price of a
    # non-terminal contact (§4.2.1 phase 2): without it a car braked by the assist learns only from the
    # timeout that pushing on does not pay.
    brake_penalty: float = 0.0
    # Before braking, try the same pedals and gear with another steering (the nearest first, from
    # ``STEER_FALLBACKS``) and drive the first one the check lets through: a safety layer that corrects the
    # action least (Dalal et al. 2018, "Safe Exploration in Continuous Action Spaces"), not only a stop. A
    # corrected decision is charged ``brake_penalty`` as a braked one; a braked one keeps the last decision's
    # (checked) steering.
    steer_fallback: bool = False

    def validate(self) -> None:
        """Refuse a margin the slot geometry cannot admit, a negative penalty, or a fallback with no assist."""
        if self.brake_penalty < 0:
            raise ParkingConfigError(f"assist.brake_penalty must be >= 0 (applied as -penalty), "
                                     f"got {self.brake_penalty!r}")
        if self.steer_fallback and not self.enabled:
            raise ParkingConfigError("assist.steer_fallback steers the brake assist's decisions: it needs "
                                     "assist.enabled")
        if not 0 <= self.margin_m < 0.25:
            raise ParkingConfigError(f"assist.margin_m must be in [0, 0.25) m (a slot leaves 0.28 m a side), "
                                     f"got {self.margin_m!r}")


@dataclass(frozen=True)
class ReplayConfig:
    """Not in the thesis, for training: replay failed scenarios (``parking.replay``). Off by default."""

    # Share of unseeded episodes that replay a failed one. Design choice: PLR (Jiang et al. 2021) replays
    # about half its episodes; a quarter keeps most training on fresh lots, the evaluation's distribution.
    failed_probability: float = 0.0
    capacity: int = 512  # failed seeds kept, oldest dropped first: ~10 rollouts' failures at 5%
    max_plays: int = 3  # a seed failed this often is dropped: some lots are (nearly) unsolvable

    def validate(self) -> None:
        """Refuse a probability outside [0, 1] or an empty queue."""
        if not 0.0 <= self.failed_probability <= 1.0:
            raise ParkingConfigError(f"replay.failed_probability must be in [0, 1], got {self.failed_probability!r}")
        if self.capacity < 1 or self.max_plays < 2:
            raise ParkingConfigError(f"replay.capacity must be >= 1 and replay.max_plays >= 2 (a first play and a "
                                     f"replay), got {self.capacity!r} and {self.max_plays!r}")


def default_rules(layout: str) -> LayoutRules:
    """The thesis's rules for a layout (``parking.layouts.LAYOUTS[layout].rules``)."""
    return lookup_layout(layout).rules


@dataclass(frozen=True)
class CurriculumPhase:
    """One curriculum phase (§4.2.1)."""

    name: str
    npvs: bool  # whether NPVs are spawned (count from LayoutRules.npv_range, or npv_range below)
    collision_penalty: float  # magnitude of the collision reward (applied as -penalty)
    collision_terminal: bool
    npv_range: tuple[int, int] | None = None  # override of the layout's NPV range
    # Perpendicular only: start the ego within this distance [m] of the target's centre (None: anywhere in the
    # drivable area, §4.2.1). Not the thesis's; a start-near-the-goal stage for seeds whose phase 1 never finds
    # the slot from random starts.
    max_start_distance_m: float | None = None


THESIS_PHASES: tuple[CurriculumPhase, ...] = (
    # §4.2.1 phase 1: "only EV, no NPV ... Collision is not penalized"
    CurriculumPhase("no_npv_free_collisions", npvs=False, collision_penalty=0.0, collision_terminal=False),
    # §4.2.1 phase 2: "NPVs chosen randomly between 0 and 20 ... collisions slightly penalized -0.1"
    CurriculumPhase("npv_soft_collisions", npvs=True, collision_penalty=0.1, collision_terminal=False),
    # §4.2.1 phase 3: "a collision (penalty weight -1) terminates the episode"
    CurriculumPhase("npv_terminal_collisions", npvs=True, collision_penalty=1.0, collision_terminal=True),
)


@dataclass(frozen=True)
class ParkingEnvConfig:
    """Full configuration of one parking environment.

    ``phase`` is 1-based; the default (last phase) is the thesis's evaluation condition: NPVs present and
    collisions terminal.
    """

    layout: str = "perpendicular"
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    obs: ObservationConfig = field(default_factory=ObservationConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    assist: BrakeAssistConfig = field(default_factory=BrakeAssistConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    rules: LayoutRules | None = None  # None = default_rules(layout)
    phases: tuple[CurriculumPhase, ...] = THESIS_PHASES
    phase: int = 3  # evaluation condition = final phase (§4.2.1 / Table 4.13)

    def __post_init__(self) -> None:
        check_layout_name(self.layout)
        if self.rules is None:
            object.__setattr__(self, "rules", default_rules(self.layout))
        self.validate()

    @property
    def layout_rules(self) -> LayoutRules:
        """The resolved rules (never None after construction)."""
        assert self.rules is not None
        return self.rules

    @property
    def current_phase(self) -> CurriculumPhase:
        """The active curriculum phase object."""
        return self.phases[self.phase - 1]

    def validate(self) -> None:
        """Validate every section; raises ParkingConfigError."""
        self.vehicle.validate()
        self.sim.validate()
        self.lidar.validate()
        self.obs.validate()
        self.reward.validate()
        self.assist.validate()
        self.replay.validate()
        if self.obs.assist_hold and not self.assist.enabled:
            raise ParkingConfigError("obs.assist_hold observes the brake assist: it needs assist.enabled")
        self.layout_rules.validate()
        if not self.phases:
            raise ParkingConfigError("at least one curriculum phase is required")
        check_phase(self.phase, len(self.phases))
        for ph in self.phases:
            if ph.collision_penalty < 0:
                raise ParkingConfigError(f"phase {ph.name!r}: collision_penalty must be >= 0")
            if ph.max_start_distance_m is not None:
                if not LAYOUTS[self.layout].bounded_start:
                    bounded = " and ".join(name for name, lot in LAYOUTS.items() if lot.bounded_start)
                    raise ParkingConfigError(f"phase {ph.name!r}: max_start_distance_m applies to the {bounded} "
                                             f"layout only (the others already start near the target)")
                if ph.max_start_distance_m <= 0:
                    raise ParkingConfigError(f"phase {ph.name!r}: max_start_distance_m must be positive")

    def replace(self, **changes: Any) -> ParkingEnvConfig:
        """A copy with top-level fields replaced (rules are re-derived if the layout changes)."""
        if "layout" in changes and "rules" not in changes:
            changes["rules"] = None
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ParkingEnvConfig:
        """From plain (JSON) values, e.g. a run's recorded ``env`` settings (``toolkit.config_values.resolved``):
        the sections as mappings (a partial one keeps the layout's defaults), the phases as a list of them."""
        return updated(cls(**{key: values[key] for key in ("layout",) if key in values}), values)

    def with_overrides(self, overrides: Mapping[str, Any]) -> ParkingEnvConfig:
        """A copy with dotted-path overrides, e.g. ``{"lidar.n_rays": 36, "obs.mode": "ego_frame"}``; a curriculum
        phase's field is ``phases.<1-based index>.<field>``, e.g. ``{"phases.2.collision_terminal": True}``.

        Unknown keys are refused with the list of valid ones, so a typo never silently does nothing.
        """
        top: dict[str, Any] = {}
        nested: dict[str, dict[str, Any]] = {}
        sections = {"vehicle", "sim", "lidar", "obs", "reward", "assist", "replay", "rules", "phases"}
        for key, value in overrides.items():
            if "." in key:
                sec, sub = key.split(".", 1)
                if sec not in sections:
                    raise ParkingConfigError(
                        f"unknown config section {sec!r}; valid options: {', '.join(sorted(sections))}"
                    )
                nested.setdefault(sec, {})[sub] = value
            else:
                top[key] = value
        valid_top = {f.name for f in dataclasses.fields(self)}
        for key in top:
            if key not in valid_top:
                raise ParkingConfigError(f"unknown config key {key!r}; valid options: {', '.join(sorted(valid_top))}")
        cfg = self.replace(**top) if top else self
        sections_changed: dict[str, Any] = {}  # applied at once: a check may span sections (obs.assist_hold)
        for sec, subs in nested.items():
            if sec == "phases":
                continue
            obj = getattr(cfg, sec) if sec != "rules" else cfg.layout_rules
            valid = {f.name for f in dataclasses.fields(obj)}
            for k in subs:
                if k not in valid:
                    raise ParkingConfigError(
                        f"unknown config key {sec}.{k!r}; valid options: {', '.join(sorted(valid))}"
                    )
            subs = {k: tuple(v) if isinstance(v, list) else v for k, v in subs.items()}
            sections_changed[sec] = dataclasses.replace(obj, **subs)
        if sections_changed:
            cfg = dataclasses.replace(cfg, **sections_changed)
        return cfg._with_phase_overrides(nested["phases"]) if "phases" in nested else cfg

    def _with_phase_overrides(self, subs: Mapping[str, Any]) -> ParkingEnvConfig:
        phases = list(self.phases)
        fields = {f.name for f in dataclasses.fields(CurriculumPhase)}
        for key, value in subs.items():
            index, _, name = key.partition(".")
            if not index.isdigit() or not 1 <= int(index) <= len(phases) or name not in fields:
                raise ParkingConfigError(f"unknown config key phases.{key!r}; valid options: phases.<1-{len(phases)}>."
                                         f"<{'|'.join(sorted(fields))}>")
            i = int(index) - 1
            phases[i] = dataclasses.replace(phases[i], **{name: tuple(value) if isinstance(value, list) else value})
        return dataclasses.replace(self, phases=tuple(phases))


def check_layout_name(layout: str) -> None:
    """Raise a ParkingConfigError naming the valid layouts if ``layout`` is not one of them."""
    lookup_layout(layout)


def check_phase(phase: int, n_phases: int) -> None:
    """Raise a ParkingConfigError unless ``1 <= phase <= n_phases``."""
    if isinstance(phase, bool) or not isinstance(phase, int) or not 1 <= phase <= n_phases:
        valid = ", ".join(str(i) for i in range(1, n_phases + 1))
        raise ParkingConfigError(f"unknown curriculum phase {phase!r}; valid options: {valid}")


def max_yaw_rate(vehicle: VehicleConfig) -> float:
    """Largest yaw rate the bicycle model can reach [rad/s] (used to normalise the observation)."""
    beta = math.atan(vehicle.rear_axle_to_cg_m / vehicle.wheelbase_m * math.tan(math.radians(vehicle.max_steer_deg)))
    v = max(vehicle.max_speed_mps, vehicle.max_reverse_speed_mps)
    return v / vehicle.rear_axle_to_cg_m * math.sin(beta)
