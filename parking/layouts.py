"""Parking-lot geometries (§4.2.1, §4.3.1) and per-episode scenarios drawn from a seed.

A lot is one :class:`Layout` in ``LAYOUTS`` (``layout(name)`` looks one up): its name, gymnasium env id,
geometry builder, default rules (:class:`LayoutRules`) and spawn sampler, and the few facts the env, config and
planner branch on. Adding a lot is adding one entry there.

Coordinates: metres, x to the right, y up, origin at the lower-left inner corner of the walls. A slot's
``yaw`` is the heading of a car driving nose-in (from the slot's opening towards its back).

Geometry decisions where the thesis gives only totals:

* perpendicular (§4.2.1: 50 x 50 m, 60 comb slots of 5 x 2.5 m, walls around): 4 rows of 15 slots - one
  row against the south wall, a back-to-back double row in the middle, one row against the north wall -
  leaving two 15 m aisles joined by 6.25 m passages at both ends of the middle island.
* skewed (§4.3.1: same area and slot size, slots inclined 60°): the same 4 x 15 rows with each 5 x 2.5 m
  slot rotated to 60° from the aisle (pitch 2.5 / sin 60° = 2.89 m, row depth 5.58 m), all slots leaning
  towards +x (one-way aisles) so the middle double row forms a herringbone.
* parallel (§4.3.1: 38 x 16 m, 3 slots, both-sided access): 3 slots of 6.0 x 2.5 m in a row along the
  north side, centred, the central one the target, with a 1 m kerb strip between the slots and the guard
  rail. 6.0 m (1.22 car lengths; with centred NPVs the gap between their bumpers is 7.1 m = 1.45 car
  lengths) is a design choice - the thesis gives no parallel slot size. The kerb strip (also a design
  choice) lets a car overhang the slot line like a real kerb does; with the rail right on the slot line a
  car could not even be 10° askew inside the slot, and the 6° success rule of §4.3.1 would be moot.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from parking.errors import ParkingConfigError
from parking.geometry import points_in_rect, polygons_overlap, rect_corners
from parking.vehicle import VehicleConfig

SLOT_LENGTH_M = 5.0  # §4.2.1: slots of 5 x 2.5 m
SLOT_WIDTH_M = 2.5  # §4.2.1
LOT_SIZE_M = 50.0  # §4.2.1: 50 x 50 m area
N_SLOTS_COMB = 60  # §4.2.1 / §4.3.1: 60 slots (perpendicular and skewed)
SKEW_DEG = 60.0  # §4.3.1: "inclined by 60°"
PARALLEL_SIZE_M = (38.0, 16.0)  # §4.3.1: 38 x 16 m
PARALLEL_SLOT_LENGTH_M = 6.0  # design choice, see module docstring
WALL_THICKNESS_M = 0.5  # design choice (a 2D guard rail, §4.3.1; only its inner face is ever touched)
PARALLEL_KERB_M = 1.0  # design choice, see module docstring
PARALLEL_SPAWN_LANE_Y_M = 9.5  # design choice: 3 m below the slot row, so any heading fits (half-diag 2.63)


@dataclass(frozen=True)
class Slot:
    """One parking slot: an oriented rectangle."""

    index: int
    cx: float
    cy: float
    yaw: float
    length: float
    width: float

    @property
    def corners(self) -> np.ndarray:
        """Corners (4, 2)."""
        return rect_corners(self.cx, self.cy, self.yaw, self.length, self.width)


@dataclass(frozen=True)
class LayoutGeometry:
    """Static geometry of one layout (the same for every episode)."""

    name: str
    width_m: float
    height_m: float
    walls: np.ndarray  # (W, 4, 2) wall boxes
    slots: tuple[Slot, ...]
    # Rectangles (x0, y0, x1, y1) the ego centre may be spawned in (perpendicular), or the aisle
    # centre lines y (skewed); see spawn functions.
    drivable: tuple[tuple[float, float, float, float], ...]

    @property
    def diagonal_m(self) -> float:
        """Length of the area's diagonal (largest ego-target distance)."""
        return math.hypot(self.width_m, self.height_m)


@dataclass(frozen=True)
class Scenario:
    """Everything that varies between episodes: target, parked cars, ego start pose."""

    layout: str
    target_index: int
    npv_slots: tuple[int, ...]
    ego_pose: tuple[float, float, float]  # x [m], y [m], yaw [rad]
    spawn_side: int = 0  # parallel: -1 = started left of the target (drives towards +x), +1 = right


@dataclass(frozen=True)
class LayoutRules:
    """Per-layout task rules (spawn, NPVs, success) of §4.2.1 and §4.3.1."""

    npv_range: tuple[int, int] = (0, 20)  # §4.2.1: 0-20 NPVs per episode (phase 2 and 3)
    # Slots the NPVs are drawn from: None = all non-target slots; k = the k slots nearest the target.
    npv_pool_nearest: int | None = None
    # Success = all four car corners inside the target slot grown by this margin on every side.
    # Design choice: the thesis says "reaches the lot"; a 4.90 m car in a 5.00 m slot needs some slack.
    slot_margin_m: float = 0.25
    # Arrival counts as success only below this alignment error (None: any error the slot admits).
    success_max_alignment_deg: float | None = None
    # Whether an arrival at or above that error ends the episode (with goal reward 0) or play continues.
    misaligned_arrival_terminates: bool = True
    success_max_speed_mps: float | None = None  # thesis: no speed condition on arrival
    heading_symmetric_slot: bool = True  # nose-in and tail-in both count; error in [0°, 90°]
    lateral_spawn_noise_m: float = 5.0  # §4.3.1: "uniform noise within ± 5 meters" (skewed, parallel)
    # Parallel only: a spawn side is drawn; this offset [m] from the target centre is the side's centre.
    spawn_side_offset_m: float = 11.0  # design choice: puts the ±5 m zone [6, 16] m from the target centre
    # Parallel only: crossing target_x + this (towards the far side) ends the episode (§4.3.1).
    far_side_offset_m: float | None = None
    # Parallel only: the forward-pass reward is paid for progress within this distance past the slot centre.
    forward_pass_zone_m: float | None = None

    def validate(self) -> None:
        """Refuse inconsistent ranges."""
        lo, hi = self.npv_range
        if not 0 <= lo <= hi:
            raise ParkingConfigError(f"rules.npv_range must satisfy 0 <= min <= max, got {self.npv_range}")
        if self.npv_pool_nearest is not None and self.npv_pool_nearest < hi:
            raise ParkingConfigError("rules.npv_pool_nearest must be >= the maximum NPV count")
        if self.slot_margin_m < 0:
            raise ParkingConfigError("rules.slot_margin_m must be >= 0")


# One try of a spawn sampler: (geometry, rng, target slot, rules, spawn side, max start distance) -> a start
# position (x, y), or None to reject the try; the caller draws the heading and checks the pose for collisions.
SpawnSampler = Callable[[LayoutGeometry, np.random.Generator, Slot, LayoutRules, int, float | None],
                        tuple[float, float] | None]


@dataclass(frozen=True)
class Layout:
    """One parking lot: everything that differs between lots, so no module branches on a lot's name."""

    name: str
    env_id: str  # its gymnasium id (registered on ``import parking``)
    build: Callable[[str], LayoutGeometry]  # the static geometry, given ``name`` (use ``build_geometry``: cached)
    rules: LayoutRules  # the thesis's rules of this lot (``default_rules``)
    spawn: SpawnSampler  # where the ego starts (§4.2.1, §4.3.1)
    # The target when none is given (§4.3.1, parallel: "the central one"); None = drawn among all slots.
    fixed_target: int | None = None
    # Whether a start side is drawn: the ego starts left or right of the target (§4.3.1, parallel's both-sided
    # access), ``Scenario.spawn_side`` says which and driving past the far side ends the episode.
    two_sided: bool = False
    # Whether the spawn honours ``CurriculumPhase.max_start_distance_m`` (the others start near the target).
    bounded_start: bool = False
    # Slots side by side in rows off an aisle, each backed by a wall or another row (§4.2.1, §4.3.1); False
    # for slots in a line along a kerb. The planner shifts its goal out of a comb slot (HybridAStarConfig).
    comb: bool = True


def _walls(width: float, height: float) -> np.ndarray:
    t = WALL_THICKNESS_M
    boxes = [
        (-t, -t, width + t, 0.0),  # south
        (-t, height, width + t, height + t),  # north
        (-t, 0.0, 0.0, height),  # west
        (width, 0.0, width + t, height),  # east
    ]
    return np.array([[(x0, y1), (x0, y0), (x1, y0), (x1, y1)] for x0, y0, x1, y1 in boxes], dtype=np.float64)


def _comb_geometry(name: str, inclination_deg: float) -> LayoutGeometry:
    """4 rows x 15 slots in the 50 x 50 m lot, slots at ``inclination_deg`` to the aisles."""
    size = LOT_SIZE_M
    n_per_row = N_SLOTS_COMB // 4
    inc = math.radians(inclination_deg)
    depth = SLOT_LENGTH_M * math.sin(inc) + SLOT_WIDTH_M * abs(math.cos(inc))  # row depth across the aisle
    pitch = SLOT_WIDTH_M / math.sin(inc)  # slot spacing along the row
    mid = 0.5 * size
    # (row centre y, nose-in heading): south wall row, middle double row, north wall row.
    down, up = -inc, inc  # headings leaning to +x; for 90° these are -90° / +90°
    rows = ((0.5 * depth, down), (mid - 0.5 * depth, up), (mid + 0.5 * depth, down), (size - 0.5 * depth, up))
    slots = []
    for cy, yaw in rows:
        for i in range(n_per_row):
            cx = mid + (i - 0.5 * (n_per_row - 1)) * pitch
            slots.append(Slot(len(slots), cx, cy, yaw, SLOT_LENGTH_M, SLOT_WIDTH_M))
    row_half = 0.5 * (n_per_row - 1) * pitch + 0.5 * (SLOT_LENGTH_M * abs(math.cos(inc)) + SLOT_WIDTH_M * math.sin(inc))
    x_lo, x_hi = mid - row_half, mid + row_half
    drivable = [(0.0, depth, size, mid - depth), (0.0, mid + depth, size, size - depth)]
    if x_lo > 5.0:  # passages around the middle island (perpendicular only: skewed rows nearly fill the width)
        drivable += [(0.0, mid - depth, x_lo, mid + depth), (x_hi, mid - depth, size, mid + depth)]
    return LayoutGeometry(name, size, size, _walls(size, size), tuple(slots), tuple(drivable))


def _parallel_geometry(name: str) -> LayoutGeometry:
    """3 slots in a row along the north kerb of the 38 x 16 m area (module docstring)."""
    w, h = PARALLEL_SIZE_M
    cy = h - PARALLEL_KERB_M - 0.5 * SLOT_WIDTH_M
    slots = tuple(
        Slot(i, 0.5 * w + (i - 1) * PARALLEL_SLOT_LENGTH_M, cy, 0.0, PARALLEL_SLOT_LENGTH_M, SLOT_WIDTH_M)
        for i in range(3)
    )
    drivable = ((0.0, 0.0, w, h - PARALLEL_KERB_M - SLOT_WIDTH_M),)
    return LayoutGeometry(name, w, h, _walls(w, h), slots, drivable)


@functools.cache
def build_geometry(layout: str) -> LayoutGeometry:
    """The static geometry of a layout (cached: it never changes)."""
    lot = _lookup(layout)
    return lot.build(lot.name)


@functools.cache
def _npv_table(layout: str, length: float, width: float) -> np.ndarray:
    geom = build_geometry(layout)
    table = np.stack([rect_corners(s.cx, s.cy, s.yaw, length, width) for s in geom.slots])
    table.setflags(write=False)
    return table


@functools.cache
def adjacent_slots(layout: str, index: int) -> frozenset[int]:
    """The slots whose outline touches slot ``index`` (side by side, back to back or corner to corner)."""
    slots = build_geometry(layout).slots
    own = slots[index]
    eps = 1e-6

    def touches(a: Slot, b: Slot) -> bool:
        return any(points_in_rect(p[None], a.cx, a.cy, a.yaw, a.length + eps, a.width + eps) for p in b.corners)

    return frozenset(s.index for s in slots if s.index != index and (touches(own, s) or touches(s, own)))


def npv_corners(geom: LayoutGeometry, npv_slots: tuple[int, ...], vehicle: VehicleConfig) -> np.ndarray:
    """Footprints (N, 4, 2) of car-sized NPV boxes centred in the given slots."""
    if not npv_slots:
        return np.zeros((0, 4, 2))
    return _npv_table(geom.name, vehicle.length_m, vehicle.width_m)[list(npv_slots)]


def ego_in_slot(x: float, y: float, yaw: float, slot: Slot, vehicle: VehicleConfig, margin: float) -> bool:
    """Whether all four ego corners lie inside ``slot`` grown by ``margin`` on every side."""
    corners = rect_corners(x, y, yaw, vehicle.length_m, vehicle.width_m)
    return points_in_rect(corners, slot.cx, slot.cy, slot.yaw, slot.length + 2 * margin, slot.width + 2 * margin)


def _pose_ok(geom: LayoutGeometry, obstacles: np.ndarray, target: Slot, pose: tuple[float, float, float],
             vehicle: VehicleConfig, clearance: float, margin: float) -> bool:
    x, y, yaw = pose
    if not (0.0 < x < geom.width_m and 0.0 < y < geom.height_m):
        return False
    ego = rect_corners(x, y, yaw, vehicle.length_m + 2 * clearance, vehicle.width_m + 2 * clearance)
    if polygons_overlap(ego, obstacles).any():
        return False
    return not ego_in_slot(x, y, yaw, target, vehicle, margin)


_MAX_SPAWN_TRIES = 1000


@functools.cache
def _area_weights(layout: str) -> np.ndarray:
    areas = np.array([(x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in build_geometry(layout).drivable])
    return areas / areas.sum()


def _spawn_anywhere(geom: LayoutGeometry, rng: np.random.Generator, target: Slot, rules: LayoutRules,
                    side: int, max_distance: float | None) -> tuple[float, float] | None:
    """A start position anywhere in the drivable area (§4.2.1), or within ``max_distance`` of the target's
    centre; None when that draw left the drivable area (the try is rejected)."""
    if max_distance is not None:
        r, angle = max_distance * math.sqrt(float(rng.random())), float(rng.uniform(-math.pi, math.pi))
        x, y = target.cx + r * math.cos(angle), target.cy + r * math.sin(angle)
        if not any(x0 <= x <= x1 and y0 <= y <= y1 for x0, y0, x1, y1 in geom.drivable):
            return None
        return x, y
    # §4.2.1: "starting point and orientation chosen randomly within the drivable area"
    k = int(rng.choice(len(geom.drivable), p=_area_weights(geom.name)))
    x0, y0, x1, y1 = geom.drivable[k]
    return float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1))


def _spawn_on_aisle(geom: LayoutGeometry, rng: np.random.Generator, target: Slot, rules: LayoutRules,
                    side: int, max_distance: float | None) -> tuple[float, float]:
    """A start on the aisle in front of the target (§4.3.1, skewed): on the nearest drivable area aligned with
    the target slot's axis, ±``rules.lateral_spawn_noise_m`` along it."""
    noise = rules.lateral_spawn_noise_m
    ux, uy = math.cos(target.yaw), math.sin(target.yaw)
    aisle_y = min(((r[1] + r[3]) / 2 for r in geom.drivable), key=lambda a: abs(a - target.cy))
    t = (target.cy - aisle_y) / uy  # walk back out of the slot along its axis to the aisle centre line
    return target.cx - t * ux + float(rng.uniform(-noise, noise)), aisle_y


def _spawn_beside(geom: LayoutGeometry, rng: np.random.Generator, target: Slot, rules: LayoutRules,
                  side: int, max_distance: float | None) -> tuple[float, float]:
    """A start on the lane below the slots, on the ``side`` of the target (§4.3.1, parallel: "left or right
    side of the area", ±``rules.lateral_spawn_noise_m`` lateral shift)."""
    noise = rules.lateral_spawn_noise_m
    return target.cx + side * rules.spawn_side_offset_m + float(rng.uniform(-noise, noise)), PARALLEL_SPAWN_LANE_Y_M


def _spawn(lot: Layout, geom: LayoutGeometry, rng: np.random.Generator, target: Slot, obstacles: np.ndarray,
           vehicle: VehicleConfig, rules: LayoutRules, clearance: float,
           max_distance: float | None = None) -> tuple[tuple[float, float, float], int]:
    """Ego start pose per §4.2.1 (perpendicular) and §4.3.1 (skewed, parallel), rejection-sampled from the
    layout's ``spawn`` proposals; ``max_distance`` keeps a start within that radius of the target's centre
    (layouts with ``bounded_start`` only)."""
    side = 0
    if lot.two_sided:
        side = -1 if rng.random() < 0.5 else 1  # §4.3.1: "randomized between the left and right side"
    for _ in range(_MAX_SPAWN_TRIES):
        yaw = float(rng.uniform(-math.pi, math.pi))  # random heading (§4.2.1, §4.3.1: 0°-360°)
        xy = lot.spawn(geom, rng, target, rules, side, max_distance)
        if xy is None:
            continue
        pose = (xy[0], xy[1], yaw)
        if _pose_ok(geom, obstacles, target, pose, vehicle, clearance, rules.slot_margin_m):
            return pose, side
    raise RuntimeError(f"no collision-free ego spawn found in {_MAX_SPAWN_TRIES} tries ({geom.name})")


PERPENDICULAR = Layout(
    name="perpendicular",
    env_id="parking/Perpendicular-v0",
    build=functools.partial(_comb_geometry, inclination_deg=90.0),  # §4.2.1: slots square to the aisles
    rules=LayoutRules(),  # §4.2.1
    spawn=_spawn_anywhere,
    bounded_start=True,
)
SKEWED = Layout(
    name="skewed",
    env_id="parking/Skewed-v0",
    build=functools.partial(_comb_geometry, inclination_deg=SKEW_DEG),
    rules=LayoutRules(
        npv_range=(0, 10),  # §4.3.1: "0 to 10 randomly selected NPVs"
        npv_pool_nearest=10,  # §4.3.1: "placed in adjacent parking slots" -> the 10 nearest slots
        success_max_alignment_deg=10.0,  # §4.3.1: goal nullified at >= 10°
        misaligned_arrival_terminates=True,  # §4.3.1: episode ends on reaching the target
    ),
    spawn=_spawn_on_aisle,
)
PARALLEL = Layout(
    name="parallel",
    env_id="parking/Parallel-v0",
    build=_parallel_geometry,
    rules=LayoutRules(
        npv_range=(0, 2),  # §4.3.1: "0 to 2 NPVs are placed in the adjacent slots"
        npv_pool_nearest=2,  # the two neighbours of the central target
        success_max_alignment_deg=6.0,  # §4.3.1: "stricter alignment error threshold of 6° upon arrival"
        # §4.3.1 makes 6° a condition for success, so a misaligned arrival just continues the episode.
        misaligned_arrival_terminates=False,
        far_side_offset_m=9.0,  # design choice: 1.5 slot lengths = beyond the far neighbour's centre
        forward_pass_zone_m=6.0,  # design choice: one slot length past the target centre
    ),
    spawn=_spawn_beside,
    fixed_target=1,  # §4.3.1: the central one of the 3 slots is the target
    two_sided=True,
    comb=False,
)
# The thesis's three CARLA lots (§4.2.1, §4.3.1), in Table 4.13's order. §4.1's garage and obstacles scenes are
# not here: they are their own env (parking.scenes.SceneEnv) with their own config, actions and reward.
LAYOUTS: dict[str, Layout] = {lot.name: lot for lot in (PERPENDICULAR, SKEWED, PARALLEL)}
LAYOUT_NAMES: tuple[str, ...] = tuple(LAYOUTS)


def layout(name: str) -> Layout:
    """The registered lot ``name``; an unknown name is refused with the valid ones."""
    lot = LAYOUTS.get(name)
    if lot is None:
        raise ParkingConfigError(f"unknown parking layout {name!r}; valid options: {', '.join(LAYOUTS)}")
    return lot


_lookup = layout  # for the functions here whose ``layout`` argument (a name) hides the function


def sample_scenario(layout: str, rng: np.random.Generator, n_npvs: int, vehicle: VehicleConfig | None = None,
                    rules: LayoutRules | None = None, clearance: float = 0.3,
                    target_index: int | None = None, max_start_distance: float | None = None) -> Scenario:
    """Draw target, NPV slots and a collision-free ego pose (§4.2.1, §4.3.1).

    ``n_npvs`` is clipped to the NPV pool; ``target_index`` fixes the target (parallel: always the centre);
    ``max_start_distance`` [m] keeps a perpendicular start near the target.
    """
    lot = _lookup(layout)
    geom = build_geometry(layout)
    vehicle = vehicle or VehicleConfig()
    rules = rules or lot.rules
    n_slots = len(geom.slots)
    if target_index is None:
        target_index = lot.fixed_target if lot.fixed_target is not None else int(rng.integers(n_slots))
    if not 0 <= target_index < n_slots:
        raise ParkingConfigError(f"target_index must be in [0, {n_slots - 1}], got {target_index}")
    target = geom.slots[target_index]
    others = [s for s in geom.slots if s.index != target_index]
    if rules.npv_pool_nearest is not None:
        others.sort(key=lambda s: (s.cx - target.cx) ** 2 + (s.cy - target.cy) ** 2)
        others = others[: rules.npv_pool_nearest]
    n = min(max(int(n_npvs), 0), len(others))
    chosen = rng.choice(len(others), size=n, replace=False) if n else np.zeros(0, dtype=int)
    npv_slots = tuple(sorted(others[int(i)].index for i in chosen))
    obstacles = np.concatenate([geom.walls, npv_corners(geom, npv_slots, vehicle)], axis=0)
    pose, side = _spawn(lot, geom, rng, target, obstacles, vehicle, rules, clearance, max_start_distance)
    return Scenario(layout, target_index, npv_slots, pose, side)


def make_scenario(layout: str, seed: int, n_npvs: int | None = None, vehicle: VehicleConfig | None = None,
                  rules: LayoutRules | None = None) -> Scenario:
    """A scenario as a pure function of ``seed`` (``n_npvs`` None = drawn from the layout's NPV range)."""
    rules = rules or _lookup(layout).rules
    rng = np.random.default_rng(seed)
    if n_npvs is None:
        lo, hi = rules.npv_range
        n_npvs = int(rng.integers(lo, hi + 1))
    return sample_scenario(layout, rng, n_npvs, vehicle, rules)


__all__ = [
    "LAYOUTS",
    "LAYOUT_NAMES",
    "Layout",
    "LayoutGeometry",
    "LayoutRules",
    "Scenario",
    "Slot",
    "build_geometry",
    "ego_in_slot",
    "layout",
    "make_scenario",
    "npv_corners",
    "sample_scenario",
]
