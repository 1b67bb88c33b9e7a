"""Typed configuration of the SUMO highway environment; defaults are the thesis's (ch. 3)."""

from __future__ import annotations

from dataclasses import dataclass, field, is_dataclass, replace
from pathlib import Path
from typing import Any, Literal, get_args

from toolkit.config_values import field_types, typed
from toolkit.errors import ToolkitError

SUMO_NETS = Path(__file__).resolve().parents[2] / "sumo_nets"

ActionSpaceName = Literal["maneuver", "low-level"]
ACTION_SPACES: tuple[str, ...] = ("maneuver", "low-level")
OvertakeControl = Literal["cruise", "acc"]
OvertakeSides = Literal["left", "both"]
# True: both maneuvers' lane changes wait for the assist; False: none do (the thesis's BE issues highway-env's
# unchecked "lane left" / "lane right", §3.1.3); "rightmost": only rightmost's, overtake changes unchecked.
LaneChangeAssist = bool | Literal["rightmost"]
TrafficPlacement = Literal["window", "column"]


@dataclass(frozen=True)
class RewardWeights:
    """Weights of Eq. 3.4, R = c_coll·R_coll + c_rml·R_rml + c_hs·R_hs (R_coll ∈ {−1, 0})."""

    collision: float
    high_speed: float
    right_lane: float


# Thesis Table 3.3 (columns: collision, speed, right lane).
STYLES: dict[str, RewardWeights] = {
    "comfort": RewardWeights(collision=30.0, high_speed=0.0, right_lane=0.8),
    "standard": RewardWeights(collision=3.0, high_speed=0.4, right_lane=0.2),
    "aggressive": RewardWeights(collision=0.0, high_speed=0.8, right_lane=0.0),
}


@dataclass(frozen=True)
class ExecutorProfile:
    """The behavior executor's settings that differ between driving styles."""

    overtake_control: OvertakeControl
    lane_change_safe_decel: float  # [m/s²]; 0 = blind-spot check only
    overtake_sides: OvertakeSides = "left"  # "both": pass on the right where the left lane is closed
    lane_change_assist: LaneChangeAssist = True


# §3.1.3: "this architecture can implement different behaviors, corresponding to different driving styles.
# For instance, the DM might indicate the EV to left-overtake vehicles at the maximum possible speed in case
# of aggressive driving behavior, while a more conservative EV might prefer following the vehicle in front,
# switching on the ACC." Comfort and standard change lanes only into gaps MOBIL's b_safe = 4 m/s² admits;
# the aggressive executor takes any gap with nobody alongside and also passes on the right (§3.1.4: aggressive
# means "a high number of overtaking maneuvers"). With one executor for every style, standard and aggressive
# drove alike; the pilots behind this choice: docs/findings.md, "Executor and traffic pilots for the aggressive
# style".
STYLE_EXECUTORS: dict[str, ExecutorProfile] = {
    "comfort": ExecutorProfile(overtake_control="acc", lane_change_safe_decel=4.0),
    "standard": ExecutorProfile(overtake_control="acc", lane_change_safe_decel=4.0),
    "aggressive": ExecutorProfile(overtake_control="acc", lane_change_safe_decel=0.0, overtake_sides="both"),
}


def _check_choice(name: str, value: str | None, choices: Any) -> None:
    """Refuse a setting outside its Literal's values (None: the style's executor decides)."""
    if value is not None and value not in get_args(choices):
        raise ToolkitError(f"{name} must be {' or '.join(map(repr, get_args(choices)))}, got {value!r}")


def style_weights(style: str) -> RewardWeights:
    try:
        return STYLES[style]
    except KeyError:
        raise ToolkitError(f"unknown style {style!r}; choose one of {', '.join(STYLES)}") from None


@dataclass(frozen=True)
class TrafficConfig:
    # Table 3.2 ("Environment settings" of the high-level DM agent): 10 vehicles per episode. §3.1.1 says
    # 15–20; with those the lanes jam below the 30–36 m/s band of Eq. 3.8 and the three styles drive alike
    # (docs/findings.md, "Earlier executors"). `--config` with {"traffic": {"npv_count": [15, 20]}} gives §3.1.1's.
    npv_count: tuple[int, int] = (10, 10)
    # NPV desired speed per lane, SUMO lane 0 (right) first [m/s]. §3.1 says only "slower on the right lane,
    # faster on the left"; Table 3.2's [20, 25, 30] are highway-env's target-speed levels of the ego. We set
    # the right lane to the thesis's comfort agent's speed (Table 3.4: 23.9 m/s, it keeps right) and 4 m/s
    # steps, so the 30–36 m/s high-speed band (§3.1.4) is only reached by passing traffic.
    lane_speeds: tuple[float, ...] = (23.0, 27.0, 31.0)
    speed_factor_std: float = 0.05  # per-vehicle spread of the desired speed around its lane's level
    # Placement window around the ego [m]; with §3.1.1's 15-20 NPVs it gives its "7 to 8 vehicles ahead of
    # the EV in a 0–100 m range": 8.1 at t = 0 over seeds 0-99 (checked by tests/test_highway_traffic.py).
    spawn_window: tuple[float, float] = (-50.0, 170.0)
    # "window": random free slots of spawn_window around the ego. "column": highway-env's placement
    # (Vehicle.create_random, highway-env 1.x): each NPV column_gap·U(0.9, 1.1) ahead of the previous one,
    # the first ahead of the ego, each on a random lane, so no two start abreast.
    placement: TrafficPlacement = "window"
    # [m] highway-env's create_random offset for Table 3.2's density 0.5 on 3 lanes at its 22.5 m/s mean
    # initial speed: (1 / 0.5)·(12 + 22.5)·exp(−5/40·3) = 47.5.
    column_gap: float = 47.5
    min_spacing: float = 20.0  # [m] between placement slots on a lane: 5 m car + 2.5 m minGap + IDM headway
    ego_clearance: float = 25.0  # [m] no NPV placed closer than this ahead/behind the ego on its lane
    # [s] traffic runs this long (the ego on ACC) before the first decision. Placed at min_spacing, closer
    # than IDM's equilibrium gap, NPVs brake hard for ~2 s after insertion; without a warm-up that braking
    # wave caused every collision of a comfort agent changing right at t < 2 s (3 of 300 episodes).
    warmup: float = 5.0
    # [m/s²] the most an NPV brakes when a gap closes on it (SUMO emergencyDecel). 9 is highway.vtypes.xml's
    # (SUMO's default for passenger cars); at the IDM's decel of 4.5 a driver cut off harder than that hits
    # the car in front instead of braking through it.
    npv_emergency_decel: float = 9.0
    # LC2013's lcKeepRight of the NPVs (sumo_nets/highway.vtypes.xml: 5, which keeps the lanes' speed order).
    # With equal lane speeds it empties the left lane; highway-env's MOBIL NPVs have no keep-right bias.
    npv_keep_right: float = 5.0


@dataclass(frozen=True)
class EgoConfig:
    max_speed: float = 36.0  # §3.1.1: 130 km/h
    max_accel: float = 3.0  # [m/s²] highway-env IDM COMFORT_ACC_MAX
    # [m/s²] braking bound of the executor's ACC: ISO 15622 caps ACC's automatic deceleration at 3.5 m/s²
    # (average over 2 s, above 20 m/s), so closing fast on slower traffic needs an early decision.
    max_decel: float = 3.5
    time_headway: float = 1.5  # [s] ACC safe time gap (§3.1.3 "keeps a safe time headway")
    standstill_gap: float = 5.0  # [m] ACC gap at standstill
    # Constant-time-gap ACC gains (a = k_gap·e_gap + k_rel·Δv), damping ratio ≈ 0.8.
    acc_gap_gain: float = 0.2
    acc_speed_gain: float = 0.7
    cruise_gain: float = 0.5  # [1/s] speed-error gain of cruise control
    lane_change_duration: float = 3.0  # [s] SUMO --lanechange.duration (notes: 3 s at ~1.07 m/s lateral)
    # [s] lane-change assist: accept a gap to the new leader/follower of at least standstill_gap + this·v.
    # The thesis gives none; 0 leaves the blind-spot check (nobody alongside) plus the safety check below.
    lane_change_headway: float = 0.0
    # [m/s²] lane-change assist's safety criterion (MOBIL's b_safe, Kesting et al. 2007): the ego must be able
    # to follow the new leader, and the new follower the ego, braking at most this; 0 = blind-spot check only.
    # None = the style's executor (STYLE_EXECUTORS).
    lane_change_safe_decel: float | None = None
    # False: the safety criterion guards only the ego behind its new leader, not the new follower behind the ego
    # (a selfish assist: it cuts in on faster traffic, which must brake harder than b_safe, or hits the ego).
    lane_change_follower_safety: bool = True
    # Longitudinal control while overtaking: "acc" follows the leader as keep lane does (with no leader it is
    # cruise control at max speed); "cruise" holds max speed whatever is ahead, so staying in overtake behind
    # traffic rear-ends it. None = the style's executor (STYLE_EXECUTORS).
    overtake_control: OvertakeControl | None = None
    # Where overtake passes: "left" only (the rule of the road), or "both", also on the right (undertaking)
    # when the left lane is closed or absent and the right lane is freer ahead. None = the style's executor.
    overtake_sides: OvertakeSides | None = None
    # Which maneuvers' lane changes wait for the assist (LaneChangeAssist). None = the style's executor.
    lane_change_assist: LaneChangeAssist | None = None
    rightmost_wait: float = 1.0  # [s] §3.1.3: change right, wait one second, repeat
    overtake_trigger_distance: float = 100.0  # [m] a leader this close counts as "ahead" (§3.1.2 x range)
    low_level_speeds: tuple[float, ...] = (20.0, 24.0, 28.0, 32.0, 36.0)  # Table 3.2: Cont(20, 36)
    initial_speed: float | None = None  # None: the ego starts at its lane's traffic speed


@dataclass(frozen=True)
class ObservationConfig:
    vehicles_count: int = 7  # §3.1.2: the EV and its V = 6 closest vehicles
    features: tuple[str, ...] = ("presence", "x", "y", "vx", "vy")  # §3.1.2: highway-env kinematics
    position_range: float = 100.0  # §3.1.2: x, y normalized from [−100, 100]
    velocity_range: float = 20.0  # §3.1.2: vx, vy normalized from [−20, 20]
    perception_distance: float = 200.0  # [m] highway-env PERCEPTION_DISTANCE = 5·MAX_SPEED
    clip: bool = True


@dataclass(frozen=True)
class HighwayConfig:
    lanes: int = 3  # §3.1.1
    step_length: float = 0.2  # [s] §3.2: simulation at 5 Hz
    decision_period: float = 1.0  # [s] §3.2: policy frequency 1 Hz
    episode_duration: float = 60.0  # [s] §3.2: episodes of at most 60 s
    style: str = "standard"
    reward_weights: RewardWeights | None = None  # custom weights; None takes the style's (Table 3.3)
    high_speed_range: tuple[float, float] = (30.0, 36.0)  # [m/s] §3.1.4 l_min, l_max of Eq. 3.8
    dense_reward_scale: float = 0.1  # §3.1.4: dense rewards mapped to [0, 0.1]
    actions: str = "maneuver"  # "maneuver" (Discrete 3, §3.1.3) or "low-level" (Discrete 5)
    traffic: TrafficConfig = field(default_factory=TrafficConfig)
    ego: EgoConfig = field(default_factory=EgoConfig)
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    net_file: Path = SUMO_NETS / "highway.net.xml"
    additional_files: tuple[Path, ...] = (SUMO_NETS / "highway.vtypes.xml", SUMO_NETS / "highway.routes.xml")

    def __post_init__(self) -> None:
        if self.reward_weights is None:
            object.__setattr__(self, "reward_weights", style_weights(self.style))
        elif self.style not in STYLES and self.style != "custom":
            style_weights(self.style)
        if self.actions not in ACTION_SPACES:
            raise ToolkitError(f"unknown action space {self.actions!r}; choose one of {', '.join(ACTION_SPACES)}")
        _check_choice("ego.overtake_control", self.ego.overtake_control, OvertakeControl)
        _check_choice("ego.overtake_sides", self.ego.overtake_sides, OvertakeSides)
        _check_choice("traffic.placement", self.traffic.placement, TrafficPlacement)
        assist = self.ego.lane_change_assist
        if not (assist is None or isinstance(assist, bool) or assist == "rightmost"):
            raise ToolkitError(f'ego.lane_change_assist must be true, false or "rightmost", got {assist!r}')
        if self.traffic.column_gap < 10:
            raise ToolkitError(f"traffic.column_gap must be >= 10 m (a car and its gap), got {self.traffic.column_gap}")
        if self.ego.lane_change_safe_decel is not None and self.ego.lane_change_safe_decel < 0:
            raise ToolkitError(f"ego.lane_change_safe_decel must be >= 0 (0: blind spot only), got "
                               f"{self.ego.lane_change_safe_decel}")
        if len(self.traffic.lane_speeds) != self.lanes:
            raise ToolkitError(f"traffic.lane_speeds needs one speed per lane ({self.lanes})")
        for name in ("step_length", "decision_period", "episode_duration"):
            if getattr(self, name) <= 0:
                raise ToolkitError(f"{name} must be positive, got {getattr(self, name)}")
        ratio = self.decision_period / self.step_length
        if abs(ratio - round(ratio)) > 1e-9:
            raise ToolkitError("decision_period must be a whole number of simulation steps")
        if self.traffic.warmup < 0:
            raise ToolkitError(f"traffic.warmup must be >= 0 s, got {self.traffic.warmup}")
        if self.traffic.npv_keep_right < 0:
            raise ToolkitError(f"traffic.npv_keep_right must be >= 0, got {self.traffic.npv_keep_right}")
        if self.traffic.npv_emergency_decel <= 0:
            raise ToolkitError(f"traffic.npv_emergency_decel must be positive, got {self.traffic.npv_emergency_decel}")
        lo, hi = self.traffic.npv_count
        if not 0 <= lo <= hi:
            raise ToolkitError(f"traffic.npv_count must satisfy 0 <= min <= max, got {self.traffic.npv_count}")
        if self.high_speed_range[1] <= self.high_speed_range[0]:
            raise ToolkitError("high_speed_range must be (l_min, l_max) with l_min < l_max")

    @property
    def executor(self) -> ExecutorProfile:
        """The executor settings: ``ego``'s where set, else the style's (custom weights: standard's)."""
        profile = STYLE_EXECUTORS.get(self.style, STYLE_EXECUTORS["standard"])
        return ExecutorProfile(
            overtake_control=self.ego.overtake_control or profile.overtake_control,
            lane_change_safe_decel=(profile.lane_change_safe_decel if self.ego.lane_change_safe_decel is None
                                    else self.ego.lane_change_safe_decel),
            overtake_sides=self.ego.overtake_sides or profile.overtake_sides,
            lane_change_assist=(profile.lane_change_assist if self.ego.lane_change_assist is None
                                else self.ego.lane_change_assist),
        )

    @property
    def substeps(self) -> int:
        return round(self.decision_period / self.step_length)

    @property
    def max_decisions(self) -> int:
        return round(self.episode_duration / self.decision_period)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> HighwayConfig:
        """Build from plain (e.g. JSON) values: overrides of the defaults, or a run's recorded settings (a
        relative path is the repository's, as run.json records it); unknown keys are refused with a clear message."""
        return _update(cls(), values)

    def with_updates(self, **values: Any) -> HighwayConfig:
        return _update(self, values)


def _update(obj: Any, values: dict[str, Any]) -> Any:
    """``obj`` with ``values``: a section given as a mapping updates ``obj``'s section (so a partial one keeps the
    rest, e.g. the §5.1 scene's traffic), any other value becomes its field's type (``config_values.typed``)."""
    known = field_types(type(obj))
    changes: dict[str, Any] = {}
    for key, value in values.items():
        if key not in known:
            raise ToolkitError(f"unknown config key {key!r} for {type(obj).__name__}; known: {', '.join(known)}")
        current = getattr(obj, key)
        if is_dataclass(current) and isinstance(value, dict):
            changes[key] = _update(current, value)
        else:
            changes[key] = typed(known[key], value)
    if "style" in changes and "reward_weights" not in changes and isinstance(obj, HighwayConfig):
        changes["reward_weights"] = None
    return replace(obj, **changes)
