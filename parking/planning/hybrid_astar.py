"""Hybrid A* parking planner and a path follower: the classical baseline of thesis §4.1 (Table 4.4).

The thesis compared its DRL agent with a Unity Hybrid A* (25 cm cells, steering {-30°, 0°, 30°}, a safety
margin around obstacles): 100% of plans found, 85% reached when the path was followed. This is the same idea
on the pymunk lots, after Dolgov et al. (2010), "Path planning for autonomous vehicles in unknown
semi-structured environments", IJRR 29(5):

* search state: rear-axle pose (x, y, yaw), continuous, closed per (xy cell, yaw bin);
* motion primitives: arcs of ``step_m`` with steering {-30°, 0°, +30°} (§4.1), forward and reverse;
* cost: length (reverse weighted), gear-change and steering penalties;
* heuristic: max of the holonomic-with-obstacles cost-to-go (an 8-connected Dijkstra over the closed-set
  grid, once per plan) and the non-holonomic-without-obstacles one (the Reeds-Shepp length, from a table
  over poses relative to the goal built once per process);
* goal: analytic Reeds-Shepp expansions (all 44 words, best few by cost) to goal poses spread over the env's
  success window (``env.planning_goal()``: a lot's slot nose-in or tail-in, the garage's open lot, the
  obstacle field's target disc on any heading), collision-checked as one numpy batch;
* collisions: the car outline (sampled every ``outline_spacing_m``, inflated by ``safety_margin_m``)
  looked up in a 10 cm clearance field of walls and parked cars (``DistanceField``), all poses of an
  expansion's six primitives in one lookup (their outline points precomputed in the node's frame), a goal
  shot's candidates in one batch (every 4th outline point first, the whole outline for the survivors).

A plan that cannot exist ends at once with ``found=False`` and a ``reason``: the start's cell cut off from
the goal's on the holonomic grid (``unreachable``), the goal pose itself blocked (``goal_blocked``); any other
search stops at ``max_expansions`` or ``time_limit_s`` (``expansion_limit``, ``time_limit``) or when the
open list runs dry (``exhausted``).

The path is then driven in the env by :func:`follow_plan` (the plan's steering as feed-forward plus
heading/cross-track feedback, one gear segment at a time, stopping to change gear; the commands through
``env.drive_action``, whatever the env's action layout), so success is measured by the env's own rules. One
planner for every layout: what differs between the lots and §4.1's scenes is what each env exposes
(``geometry``, ``npv_polygons``, ``planning_goal()``, ``drive_action()``, ``config.vehicle``).
"""

from __future__ import annotations

import functools
import heapq
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from parking.config import VehicleConfig
from parking.distance_field import DistanceField
from parking.geometry import wrap_angle
from parking.goal_window import GoalWindow
from parking.guidance import grid_distances
from parking.planning.reeds_shepp import RSPath, candidates, sample, sample_batch, scalar_candidates
from toolkit.config_values import from_resolved


@dataclass(frozen=True)
class HybridAStarConfig:
    """Planner settings."""

    xy_resolution_m: float = 0.5  # closed-set and heuristic cell; the thesis's Unity planner used 0.25 m (§4.1)
    yaw_bins: int = 72  # 5° heading bins
    step_m: float = 1.0  # primitive arc length: longer than a cell diagonal so each expansion leaves its cell
    steer_deg: tuple[float, ...] = (-30.0, 0.0, 30.0)  # §4.1: three steering angles
    sample_m: float = 0.25  # collision samples along a primitive
    safety_margin_m: float = 0.15  # clearance kept to walls and cars (§4.1's "safety margin")
    field_resolution_m: float = 0.1  # clearance-field cell
    reverse_cost: float = 1.5  # cost multiplier per metre driven backwards
    gear_change_cost: float = 3.0  # [m-equivalent] per forward/reverse switch
    steer_cost: float = 0.2  # per primitive with non-zero steering
    steer_change_cost: float = 0.2  # per change of steering between primitives
    shot_distance_m: float = 20.0  # try analytic Reeds-Shepp expansions from nodes this close (RS length) ...
    # ... on every n-th such expansion, every one within ``shot_radius_m`` of the goal. 6 (so every expansion within
    # 6 m) rather than 3: on 1,000 parallel seeds not among the evaluation's (2,000,000 + i), first plans took 32%
    # fewer expansions and 37% fewer shots (p99 0.67 -> 0.38 s, paths as long); docs/findings.md, "Hybrid A* speed".
    shot_every: int = 6
    shot_radius_m: float | None = None  # None: ``step_m`` * shot_every
    shot_candidates: int = 4  # Reeds-Shepp words checked per try, cheapest first ...
    shot_goals: int = 2  # ... towards this many goal poses, the nearest by Reeds-Shepp length
    # Weighted A*: paths at most this factor above optimal; 3 rather than 2 halved the median and the worst of 20
    # parallel plans (0.087 -> 0.048 s, 3.9 -> 2.6 s, same 20/20 found; docs/findings.md, "Hybrid A* speed").
    heuristic_weight: float = 3.0
    outline_spacing_m: float = 0.2  # car outline samples; clearance grows by half of it
    # The goal pose is the slot centre moved this far towards the opening (backed windows only: comb slots, the
    # garage's walled lots): a 4.90 m car in a 5.00 m slot is 5 cm from a wall or the NPV behind, closer than
    # any margin; the env's success window (0.25 m margin) still holds.
    goal_shift_m: float = 0.25
    # Goal poses beyond the nominal one: offsets inside the success window less this much (design choice: twice
    # the ~0.1 m the follower ends off its path's end), at most ``max_goals`` offsets (x2 for two headings).
    goal_tolerance_m: float = 0.2
    max_goals: int = 3
    # A backed window's nominal goal stays this far inside its edge towards the opening: what the 0.25 m shift
    # leaves of the lots' +-0.30 m (4.90 m car, 5.00 m slot, 0.25 m margin), the setting the lots were measured
    # with; the garage's 5.3 m lot (+-0.20 m, no margin) then gets 0.15 m.
    goal_edge_m: float = 0.05
    # Headings of the goal poses where any heading counts (the obstacle field's target point, §4.1.1): design
    # choice, every 45°; the search can arrive on any, the analytic expansions aim at the 2 nearest.
    any_heading_goals: int = 8
    # Bounds: a plan that finds nothing stops at the first of these and says so (``PlannedPath.info["reason"]``).
    # 20k expansions: above the most (16,483) any first plan of 1,000 parallel evaluation episodes needed at the
    # defaults (docs/findings.md, "Hybrid A* speed"); 5 s: 10x issue 35's 99th-percentile target (a wall-clock
    # bound, so on a loaded machine not reproducible: time_limit_s=inf bounds by expansions only).
    max_expansions: int = 20_000
    time_limit_s: float = 5.0
    # Reeds-Shepp heuristic table: goal-frame poses within this half-width, at this cell (yaw: ``yaw_bins``).
    # Beyond it the holonomic term alone (the two agree within a few metres there).
    rs_table_half_width_m: float = 16.0
    rs_table_resolution_m: float = 0.5

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> HybridAStarConfig:
        """From plain (JSON) values, e.g. ``toolkit plan``'s recorded ``planner`` settings; unknown keys refused."""
        return from_resolved(cls, values)


@dataclass
class PlannedPath:
    """A planned path of rear-axle poses (x, y, yaw, reverse) and its statistics."""

    poses: list[tuple[float, float, float, bool]]
    found: bool
    expansions: int
    plan_time_s: float
    length_m: float = 0.0
    gear_changes: int = 0
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def reason(self) -> str:
        """Why the search ended: ``found`` or one of the module docstring's no-path reasons."""
        return str(self.info.get("reason", "found" if self.found else "unknown"))


@dataclass(frozen=True)
class Scene:
    """What a plan needs of an episode: the lot, its obstacles, the start and the goal poses (rear axle)."""

    width_m: float
    height_m: float
    obstacles: np.ndarray  # (K, n, 2) convex polygons: walls and parked cars
    start: tuple[float, float, float]  # rear-axle pose
    goals: tuple[tuple[float, float, float], ...]  # rear-axle poses, any of which will do


@functools.lru_cache(maxsize=4)
def _rs_table(radius: float, half_width: float, res: float, yaw_bins: int) -> np.ndarray:
    """Shortest Reeds-Shepp length [m] between the origin pose and each cell-centre pose (x, y, yaw bin).

    The length is symmetric (a path driven backwards joins the same poses) and depends only on the relative
    pose, so one table serves every goal. Only the quadrant x, y >= 0 is computed: reflection
    (x, -y, -yaw) and time-flip (-x, y, -yaw) give the same length (Reeds & Shepp 1990, §7), so the other three
    are copies. ~0.5-1 s once per process (0.5 m, 72 bins, ±16 m).
    """
    half = int(round(half_width / res))
    q = res * np.arange(half + 1)
    yaws = (np.arange(yaw_bins) + 0.5) * 2 * math.pi / yaw_bins
    gx, gy, gyaw = np.meshgrid(q, q, yaws, indexing="ij")
    pts = np.stack([gx.ravel(), gy.ravel(), gyaw.ravel()], axis=1)
    quad = np.empty(len(pts))
    chunk = 20_000  # bounds the (44, chunk, 5) candidate array to ~35 MB
    for i in range(0, len(pts), chunk):
        part = pts[i:i + chunk]
        phi = np.where(part[:, 2] > math.pi, part[:, 2] - 2 * math.pi, part[:, 2])
        lengths, _ = candidates(part[:, 0] / radius, part[:, 1] / radius, phi)
        quad[i:i + chunk] = radius * lengths.min(axis=0)
    quad = quad.reshape(half + 1, half + 1, yaw_bins)
    mirrored = quad[:, :, ::-1]  # yaw bin k -> bins - 1 - k: the heading negated
    table = np.empty((2 * half + 1, 2 * half + 1, yaw_bins), dtype=np.float32)
    table[half:, half:] = quad
    table[half::-1, half:] = mirrored  # -x
    table[half:, half::-1] = mirrored  # -y
    table[half::-1, half::-1] = quad  # -x, -y
    return table


def clearance_field(obstacles: np.ndarray, width: float, height: float, resolution: float,
                    cap_m: float = 1.5) -> DistanceField:
    """A :class:`DistanceField` of ``obstacles`` (any convex polygons: walls too), built for the planner.

    Rectangles (every wall and parked car of the lots) get the closed-form box distance in a window around
    them, ~5x faster than the generic edge distance ``DistanceField`` uses for parked cars; other polygons
    fall back to it. ``cap_m`` 1.5 m exceeds every clearance the planner asks (0.32 m outline, 0.77 m
    heuristic disc), so the field stays exact where it matters and the windows small.
    """
    f = DistanceField.__new__(DistanceField)
    f.res = resolution
    f.nx, f.ny = int(math.ceil(width / resolution)), int(math.ceil(height / resolution))
    grid = np.full((f.nx, f.ny), cap_m)
    generic = []
    for poly in obstacles:
        e1, e2 = poly[1] - poly[0], poly[2] - poly[1]
        if len(poly) != 4 or abs(float(e1 @ e2)) > 1e-9 * (e1 @ e1 + e2 @ e2):
            generic.append(poly)
            continue
        lo = np.floor((poly.min(axis=0) - cap_m) / resolution).astype(int)
        hi = np.ceil((poly.max(axis=0) + cap_m) / resolution).astype(int)
        i0, j0, i1, j1 = max(lo[0], 0), max(lo[1], 0), min(hi[0], f.nx), min(hi[1], f.ny)
        if i0 >= i1 or j0 >= j1:
            continue
        xs = (np.arange(i0, i1) + 0.5)[:, None] * resolution
        ys = (np.arange(j0, j1) + 0.5)[None, :] * resolution
        c = poly.mean(axis=0)
        l1, l2 = math.hypot(*e1), math.hypot(*e2)
        u1, u2 = e1 / l1, e2 / l2
        a = np.abs((xs - c[0]) * u1[0] + (ys - c[1]) * u1[1]) - 0.5 * l1
        b = np.abs((xs - c[0]) * u2[0] + (ys - c[1]) * u2[1]) - 0.5 * l2
        d = np.hypot(np.maximum(a, 0.0), np.maximum(b, 0.0))
        np.minimum(grid[i0:i1, j0:j1], d, out=grid[i0:i1, j0:j1])
    if generic:
        other = DistanceField(np.array(generic), width, height, resolution, cap_m)
        np.minimum(grid, other.grid, out=grid)
    f.grid = grid
    return f


class FlatField:
    """A :class:`DistanceField`'s grid padded with one ring of zero cells and flattened, for the search's
    lookups: one floor, clip and ``take`` per call where ``DistanceField.lookup`` masks out-of-grid points (the
    same values: 0 outside the grid)."""

    def __init__(self, field_: DistanceField) -> None:
        self.res, self.nx, self.ny = field_.res, field_.nx, field_.ny
        grid = np.zeros((field_.nx + 2, field_.ny + 2))
        grid[1:-1, 1:-1] = field_.grid
        self.flat = grid.ravel()
        self.stride = field_.ny + 2

    def lookup(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Distance at the cells holding points (x, y) (arrays of one shape); 0 outside the grid."""
        ix = np.floor(x / self.res)
        iy = np.floor(y / self.res)
        np.minimum(np.maximum(ix, -1.0, out=ix), self.nx, out=ix)  # np.clip's wrapper costs more than the work
        np.minimum(np.maximum(iy, -1.0, out=iy), self.ny, out=iy)
        ix += 1.0
        ix *= self.stride
        ix += iy
        ix += 1.0
        return self.flat.take(ix.astype(np.intp))


class HybridAStarPlanner:
    """Plans from the ego's pose into the success window of a parking env's episode (a CARLA lot's
    :class:`parking.env.ParkingEnv` or a §4.1 :class:`parking.scenes.SceneEnv`; ``vehicle``: the env's car)."""

    def __init__(self, config: HybridAStarConfig | None = None, vehicle: VehicleConfig | None = None) -> None:
        self.cfg = config or HybridAStarConfig()
        self.vehicle = vehicle or VehicleConfig()
        v = self.vehicle
        self.lr = v.rear_axle_to_cg_m
        self.radius = v.wheelbase_m / math.tan(math.radians(v.max_steer_deg))  # rear-axle turning radius
        # Car outline relative to the rear axle, sampled every outline_spacing_m.
        x0, x1 = self.lr - 0.5 * v.length_m, self.lr + 0.5 * v.length_m
        hw = 0.5 * v.width_m
        pts = []
        for (ax, ay), (bx, by) in zip(((x0, -hw), (x1, -hw), (x1, hw), (x0, hw)),
                                      ((x1, -hw), (x1, hw), (x0, hw), (x0, -hw)), strict=True):
            n = max(2, int(math.ceil(math.hypot(bx - ax, by - ay) / self.cfg.outline_spacing_m)))
            for k in range(n):
                pts.append((ax + (bx - ax) * k / n, ay + (by - ay) * k / n))
        self._outline = np.array(pts)
        # Lookup is to the nearest cell centre (error <= half a cell diagonal); an edge can pass between two
        # outline samples by at most half their spacing.
        self._clearance = (self.cfg.safety_margin_m + self.cfg.field_resolution_m * math.sqrt(0.5)
                           + 0.5 * self.cfg.outline_spacing_m)
        # Primitive table: for each (steer, direction) the sampled relative rear-axle poses.
        self._prims: list[tuple[float, float]] = []
        rels = []
        for direction in (1.0, -1.0):
            for steer in self.cfg.steer_deg:
                kind = "S" if steer == 0 else ("L" if steer > 0 else "R")
                radius = self.vehicle.wheelbase_m / math.tan(math.radians(abs(steer))) if steer else 1.0
                rel = sample((0.0, 0.0, 0.0), RSPath(((kind, direction * self.cfg.step_m),)), radius,
                             self.cfg.sample_m)[1:, :3]
                self._prims.append((steer, direction))
                rels.append(rel)
        self._rel = np.stack(rels)  # (P, S, 3)
        # The same samples' outline points in the node's frame, (P, S * outline): an expansion's collision check is
        # then one rotation, one translation and one lookup of all its primitives (``_prims_free``).
        rc, rs_ = np.cos(self._rel[..., 2:3]), np.sin(self._rel[..., 2:3])
        ox, oy = self._outline[:, 0], self._outline[:, 1]
        n_prims = len(self._prims)
        self._prim_ox = (self._rel[..., 0:1] + rc * ox - rs_ * oy).reshape(n_prims, -1)
        self._prim_oy = (self._rel[..., 1:2] + rs_ * ox + rc * oy).reshape(n_prims, -1)
        self._rs_table: np.ndarray | None = None
        self._rs_view: memoryview | None = None

    def rs_table(self) -> np.ndarray:
        """The Reeds-Shepp heuristic table (built on first use, shared by planners of the same car)."""
        if self._rs_table is None:
            c = self.cfg
            self._rs_table = _rs_table(self.radius, c.rs_table_half_width_m, c.rs_table_resolution_m, c.yaw_bins)
        return self._rs_table

    # ------------------------------------------------------------------------------------------ collision
    def _prims_free(self, flat: FlatField, x: float, y: float, yaw: float, clearance: float) -> np.ndarray:
        """Collision-free mask (P,) of the primitives from rear-axle pose (x, y, yaw): each one's sampled poses
        clear by more than ``clearance``, all in one lookup (the outline points precomputed in the node's frame;
        ``_poses_clearance``'s test to round-off, ``tests/test_planning_batched.py``)."""
        c, s = math.cos(yaw), math.sin(yaw)
        px, py = self._prim_ox, self._prim_oy
        d = flat.lookup(x + c * px - s * py, y + s * px + c * py)
        return d.min(axis=1) > clearance

    def _poses_clearance(self, flat: FlatField, poses: np.ndarray, outline: np.ndarray | None = None) -> np.ndarray:
        """The car outline's clearance (M,) at rear-axle poses (M, 3): the least distance to an obstacle over its
        points (over ``outline``'s, a subset of the car's, if given). A pose is free when it exceeds the margin."""
        c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
        outline = self._outline if outline is None else outline
        ox, oy = outline[:, 0], outline[:, 1]
        d = flat.lookup(poses[:, 0:1] + c * ox - s * oy, poses[:, 1:2] + s * ox + c * oy)
        return d.min(axis=1)

    def _holonomic(self, field_: DistanceField, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
        """Cost-to-go [m] of the rear axle from each closed-set cell to the nearest goal, through cells a
        0.8-car-wide disc fits in (8-connected Dijkstra, once per plan), and that free mask."""
        res = self.cfg.xy_resolution_m
        nx, ny = int(math.ceil(scene.width_m / res)), int(math.ceil(scene.height_m / res))
        xs = (np.arange(nx) + 0.5) * res
        ys = (np.arange(ny) + 0.5) * res
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        # 0.8 x half the car's width: a disc around the rear axle well inside the car (its half width and the
        # 0.99 m from axle to rear bumper) even after the half-cell rounding of the lookup, so a cut-off cell
        # is really cut off for the car.
        free = field_.lookup(np.stack([gx, gy], axis=2)) > 0.5 * self.vehicle.width_m * 0.8
        sources = [(min(max(int(gx_ / res), 0), nx - 1), min(max(int(gy_ / res), 0), ny - 1))
                   for gx_, gy_, _ in scene.goals]
        return grid_distances(free, sources, res).reshape(nx, ny), free

    def scene(self, env: Any) -> Scene:
        """The planning problem of an env's current episode (after ``reset``): its walls and boxes as the env's
        lidar and sim see them, the ego's rear axle, and goal poses inside the env's success window
        (``env.planning_goal()``, a :class:`parking.goal_window.GoalWindow`)."""
        e = env.unwrapped if hasattr(env, "unwrapped") else env
        if e.config.vehicle != self.vehicle:
            raise ValueError("the planner's car is not the env's (plan with HybridAStarPlanner(vehicle="
                             "env.unwrapped.config.vehicle))")
        g = e.geometry
        x, y, yaw = e.sim.pose
        start = (x - self.lr * math.cos(yaw), y - self.lr * math.sin(yaw), yaw)
        obstacles = np.concatenate([g.walls, e.npv_polygons], axis=0)  # what the env's lidar and sim see
        return Scene(g.width_m, g.height_m, obstacles, start, self.goal_poses(e.planning_goal()))

    def goal_poses(self, win: GoalWindow) -> tuple[tuple[float, float, float], ...]:
        """Rear-axle goal poses spread over a success window, nominal first.

        Backed windows move the nominal pose ``goal_shift_m`` towards the opening, at most to ``goal_edge_m``
        inside the window's edge. The others: half the remaining slack and all of it, along the window's axis
        and across it, less what the follower may miss by (``goal_tolerance_m``), at most ``max_goals`` offsets
        (more goals make more analytic expansions connect: a parallel slot's 1.6 m of slack is most of the
        manoeuvre); each on every heading that counts (``any_heading_goals`` spread round the circle where any
        does; a round window's offsets then lie along each heading, so inside its disc). A pose the car does not
        fit in with the safety margin is dropped by the search.
        """
        cfg = self.cfg
        room = win.half_along_m - cfg.goal_edge_m  # + 1e-9: the lots' 0.25 m must not become 0.2499...
        shift = (cfg.goal_shift_m if cfg.goal_shift_m <= room + 1e-9 else max(room, 0.0)) if win.backed else 0.0
        along = win.half_along_m - shift - cfg.goal_tolerance_m
        across = win.half_across_m - cfg.goal_tolerance_m
        offsets = [(0.0, 0.0)]
        for slack, axis in ((along, 0), (across, 1)):
            if slack > 0.05:
                for o in (0.5 * slack, -0.5 * slack, slack, -slack):
                    offsets.append((o, 0.0) if axis == 0 else (0.0, o))
        n = cfg.any_heading_goals
        headings = win.headings if win.headings is not None else tuple(2 * math.pi * k / n for k in range(n))
        c0, s0 = math.cos(win.yaw), math.sin(win.yaw)
        gcx, gcy = win.cx - shift * c0, win.cy - shift * s0
        goals = []
        for a, b in offsets[:cfg.max_goals]:
            for y_ in headings:
                c, s = (math.cos(y_), math.sin(y_)) if win.round else (c0, s0)
                cx, cy = gcx + a * c - b * s, gcy + a * s + b * c  # the car's centre
                goals.append((cx - self.lr * math.cos(y_), cy - self.lr * math.sin(y_), wrap_angle(y_)))
        return tuple(goals)

    # --------------------------------------------------------------------------------------------- search
    def plan(self, env: Any) -> PlannedPath:
        """Plan for the env's current episode (call after ``reset``). The Reeds-Shepp table, built once per
        process (~1-3 s), is not part of the planning time."""
        self.rs_table()
        t0 = time.perf_counter()
        return self.plan_scene(self.scene(env), t0)

    def plan_scene(self, scene: Scene, t0: float | None = None) -> PlannedPath:
        """Plan for ``scene``; ``t0`` (``perf_counter``) is when the planning time starts counting."""
        cfg = self.cfg
        t0 = time.perf_counter() if t0 is None else t0
        table = self.rs_table()
        field_ = clearance_field(scene.obstacles, scene.width_m, scene.height_m, cfg.field_resolution_m)
        flat = FlatField(field_)
        start, goals = scene.start, list(scene.goals)

        def done(reason: str, expansions: int = 0, **extra: Any) -> PlannedPath:
            return PlannedPath([], False, expansions, time.perf_counter() - t0, info={"reason": reason, **extra})

        # A start inside the margin (the env spawns >= 0.3 m from obstacles, the margin asks 0.32 m) plans with
        # the start's own clearance, or the car could never leave.
        clearance = min(self._clearance, float(self._poses_clearance(flat, np.array([start]))[0]) - 1e-6)
        if clearance <= 0.0:
            return done("start_blocked")
        goals = [gp for gp, d in zip(goals, self._poses_clearance(flat, np.array(goals).reshape(-1, 3)), strict=True)
                 if d > clearance]
        if not goals:
            return done("goal_blocked")
        hgrid, hfree = self._holonomic(field_, Scene(scene.width_m, scene.height_m, scene.obstacles, start,
                                                     tuple(goals)))
        res = cfg.xy_resolution_m
        nxc, nyc = hgrid.shape
        si, sj = int(start[0] / res), int(start[1] / res)
        if 0 <= si < nxc and 0 <= sj < nyc and hfree[si, sj] and not math.isfinite(hgrid[si, sj]):
            return done("unreachable")
        tres, tbins = cfg.rs_table_resolution_m, cfg.yaw_bins
        thalf = (table.shape[0] - 1) // 2
        gframes = [(gx_, gy_, math.cos(gyaw), math.sin(gyaw), gyaw) for gx_, gy_, gyaw in goals]
        yaw_scale = tbins / (2 * math.pi)
        # the tables as flat memoryviews: an index gives the same number as numpy's, as a Python float, ~5x faster
        t_ni, t_nj, t_flat = table.shape[0], table.shape[1], self._rs_flat()
        h_flat = memoryview(np.ascontiguousarray(hgrid, dtype=np.float64).reshape(-1))

        def rs_h(px: float, py: float, pyaw: float) -> float:
            best = math.inf
            for gx_, gy_, c, s, gyaw in gframes:
                dx, dy = px - gx_, py - gy_
                i = int(round((c * dx + s * dy) / tres)) + thalf
                j = int(round((-s * dx + c * dy) / tres)) + thalf
                if 0 <= i < t_ni and 0 <= j < t_nj:
                    k = int(((pyaw - gyaw) % (2 * math.pi)) * yaw_scale) % tbins
                    best = min(best, t_flat[(i * t_nj + j) * tbins + k])
                else:
                    best = min(best, math.hypot(dx, dy))
            return best

        def h(px: float, py: float, pyaw: float) -> tuple[float, float]:
            i, j = int(px / res), int(py / res)
            hol = h_flat[i * nyc + j] if 0 <= i < nxc and 0 <= j < nyc else math.inf
            rs = rs_h(px, py, pyaw)
            return (max(hol, rs) if math.isfinite(hol) else rs), rs

        def key(px: float, py: float, pyaw: float) -> tuple[int, int, int]:
            return (int(px // res), int(py // res), int((pyaw % (2 * math.pi)) * yaw_scale) % tbins)

        nodes: list[tuple[float, float, float, float, int, float, float]] = []  # x, y, yaw, g, parent, steer, dir
        nodes.append((*start, 0.0, -1, 0.0, 0.0))
        best: dict[tuple[int, int, int], float] = {key(*start): 0.0}
        closed: set[tuple[int, int, int]] = set()
        w_h = cfg.heuristic_weight
        h0, rs0 = h(*start)
        heap: list[tuple[float, int, int, float]] = [(w_h * h0, 0, 0, rs0)]
        counter, expansions, near, shots = 1, 0, 0, 0
        shot: np.ndarray | None = None
        end_node = -1
        reason = "exhausted"
        end_x, end_y, end_yaw = self._rel[:, -1, 0], self._rel[:, -1, 1], self._rel[:, -1, 2]
        shot_radius = cfg.step_m * cfg.shot_every if cfg.shot_radius_m is None else cfg.shot_radius_m
        while heap:
            if expansions >= cfg.max_expansions:
                reason = "expansion_limit"
                break
            if expansions % 64 == 0 and time.perf_counter() - t0 > cfg.time_limit_s:
                reason = "time_limit"
                break
            _, _, ni, rs_left = heapq.heappop(heap)
            nx_, ny_, nyaw, ng, _, nsteer, ndir = nodes[ni]
            k0 = key(nx_, ny_, nyaw)
            if k0 in closed:
                continue
            closed.add(k0)
            expansions += 1
            if rs_left < cfg.shot_distance_m:
                near += 1
                if rs_left < shot_radius or near % cfg.shot_every == 1 or cfg.shot_every == 1:
                    shots += 1
                    shot = self._goal_shot(flat, (nx_, ny_, nyaw), goals, clearance)
                    if shot is not None:
                        end_node = ni
                        break
            c, s = math.cos(nyaw), math.sin(nyaw)
            ok = self._prims_free(flat, nx_, ny_, nyaw, clearance)
            if not ok.any():
                continue
            ex = nx_ + c * end_x - s * end_y  # the primitives' end poses
            ey = ny_ + s * end_x + c * end_y
            eyaw = nyaw + end_yaw
            for (steer, direction), free, cx, cy, cyaw in zip(self._prims, ok.tolist(), ex.tolist(), ey.tolist(),
                                                              eyaw.tolist(), strict=True):
                if not free:
                    continue
                k = key(cx, cy, cyaw)
                if k in closed:
                    continue
                cost = cfg.step_m * (1.0 if direction > 0 else cfg.reverse_cost)
                if ndir and direction != ndir:
                    cost += cfg.gear_change_cost
                if steer:
                    cost += cfg.steer_cost
                if ni and steer != nsteer:
                    cost += cfg.steer_change_cost
                cg = ng + cost
                if cg < best.get(k, math.inf):
                    best[k] = cg
                    nodes.append((cx, cy, cyaw, cg, ni, steer, direction))
                    hh, rs = h(cx, cy, cyaw)
                    heapq.heappush(heap, (cg + w_h * hh, counter, len(nodes) - 1, rs))
                    counter += 1
        dt = time.perf_counter() - t0
        if shot is None:
            return PlannedPath([], False, expansions, dt, info={"nodes": len(nodes), "shots": shots, "reason": reason})
        chain = []
        i = end_node
        while i >= 0:
            chain.append(i)
            i = nodes[i][4]
        chain.reverse()
        parts = [np.array([[start[0], start[1], start[2], 0.0]])]
        for a, b in zip(chain, chain[1:], strict=False):
            steer, direction = nodes[b][5], nodes[b][6]
            kind = "S" if steer == 0 else ("L" if steer > 0 else "R")
            radius = self.vehicle.wheelbase_m / math.tan(math.radians(abs(steer))) if steer else 1.0
            parts.append(sample(nodes[a][:3], RSPath(((kind, direction * cfg.step_m),)), radius, 0.1)[1:])
        parts.append(shot[1:])
        arr = np.concatenate(parts)
        if len(arr) > 1:
            arr[0, 3] = arr[1, 3]
        poses_out = [(float(a), float(b), float(c), bool(d)) for a, b, c, d in arr]
        length = float(np.hypot(np.diff(arr[:, 0]), np.diff(arr[:, 1])).sum())
        changes = int(np.count_nonzero(np.diff(arr[1:, 3])))
        return PlannedPath(poses_out, True, expansions, dt, length, changes,
                           {"nodes": len(nodes), "shots": shots, "reason": "found"})

    def _rs_lookup(self, pose: tuple[float, float, float], goal: tuple[float, float, float]) -> float:
        """Reeds-Shepp length from the table (Euclidean beyond it)."""
        table, res = self.rs_table(), self.cfg.rs_table_resolution_m
        half = (table.shape[0] - 1) // 2
        c, s = math.cos(goal[2]), math.sin(goal[2])
        dx, dy = pose[0] - goal[0], pose[1] - goal[1]
        i, j = int(round((c * dx + s * dy) / res)) + half, int(round((-s * dx + c * dy) / res)) + half
        if 0 <= i < table.shape[0] and 0 <= j < table.shape[1]:
            k = int(((pose[2] - goal[2]) % (2 * math.pi)) * table.shape[2] / (2 * math.pi)) % table.shape[2]
            return self._rs_flat()[(i * table.shape[1] + j) * table.shape[2] + k]
        return math.hypot(dx, dy)

    def _rs_flat(self) -> memoryview:
        """The Reeds-Shepp table as a flat memoryview (its float32 numbers as Python floats)."""
        if self._rs_view is None:
            self._rs_view = memoryview(np.ascontiguousarray(self.rs_table()).reshape(-1))
        return self._rs_view

    def _goal_shot(self, flat: FlatField, pose: tuple[float, float, float],
                   goals: list[tuple[float, float, float]], clearance: float) -> np.ndarray | None:
        """The cheapest collision-free Reeds-Shepp path from ``pose`` to one of ``goals`` (poses (n, 4)), or None.

        Candidates are ranked by the search's own cost (reverse metres, gear changes); the ``shot_candidates``
        best are checked at 0.5 m (all in one batch: most fail there), the first that passes then at 0.1 m.
        """
        cfg = self.cfg
        r = self.radius
        cands: list[tuple[float, str, tuple[float, ...]]] = []
        if len(goals) > cfg.shot_goals:  # the goals nearest by Reeds-Shepp length (table) only: each costs ~0.1 ms
            goals = sorted(goals, key=lambda g: self._rs_lookup(pose, g))[:cfg.shot_goals]
        rev_extra, gear = cfg.reverse_cost - 1.0, cfg.gear_change_cost
        c, s = math.cos(pose[2]), math.sin(pose[2])
        for gx_, gy_, gyaw in goals:
            dx, dy = gx_ - pose[0], gy_ - pose[1]
            x, y, phi = (c * dx + s * dy) / r, (-s * dx + c * dy) / r, wrap_angle(gyaw - pose[2])
            for kinds, lens in scalar_candidates(x, y, phi):
                # RSPath's length, reverse metres and cusps over the segments longer than 1e-9 radii, in one loop
                # (the same sums in the same order as RSPath's: the ranking is the one-by-one code's)
                length = rev = 0.0
                cusps = 0
                last: bool | None = None
                for v in lens:
                    if abs(v) > 1e-9:
                        a = abs(r * v)
                        length += a
                        neg = v < 0
                        if neg:
                            rev += a
                        if last is not None and neg != last:
                            cusps += 1
                        last = neg
                if last is not None:
                    cands.append((length + rev_extra * rev + gear * cusps, kinds, lens))
        cands.sort(key=lambda t: t[0])
        paths = [RSPath(tuple((k, r * v) for k, v in zip(kinds, lens, strict=False) if abs(v) > 1e-9))
                 for _, kinds, lens in cands[:cfg.shot_candidates]]
        if not paths:
            return None
        coarse, firsts = sample_batch(pose, paths, r, 0.5)
        # Every 4th outline point first: a blocked candidate nearly always shows there, and only the survivors
        # need the whole outline and the start pose (the verdict of checking all at once, with fewer lookups).
        ok = np.minimum.reduceat(self._poses_clearance(flat, coarse, self._outline[::4]), firsts) > clearance
        if ok.any():
            ok &= np.minimum.reduceat(self._poses_clearance(flat, coarse), firsts) > clearance
            ok &= bool(self._poses_clearance(flat, np.array([pose]))[0] > clearance)
        for path, free in zip(paths, ok.tolist(), strict=True):
            if not free:
                continue  # a coarse pass first: most blocked candidates fail there
            pts = sample(pose, path, r, 0.1)
            end = pts[-1]
            if min(math.hypot(end[0] - g[0], end[1] - g[1]) + abs(wrap_angle(end[2] - g[2])) for g in goals) > 1e-6:
                continue  # cannot happen for a correct word; kept so a formula slip fails the shot, not the car
            if (self._poses_clearance(flat, pts[:, :3]) > clearance).all():
                return pts
        return None


def hold_action(env: Any) -> np.ndarray:
    """No throttle, full brake, forward gear, in the env's action layout (``env.drive_action``)."""
    e = env.unwrapped if hasattr(env, "unwrapped") else env
    return e.drive_action(0.0, 0.0, 1.0, False)


class PathFollower:
    """Drives the env along ``plan`` one decision at a time, one gear segment after another, stopping to change
    gear: ``action()`` gives the next command, or None once the car stands at the path's end.

    Steering = the plan's own steering (feed-forward, recovered from the path's curvature) plus feedback on
    heading and cross-track error at the rear axle (position-only pure pursuit cannot execute the short
    turning-on-the-spot segments parking paths end with). With ``preview`` the feed-forward is the mean
    curvature of the stretch the car covers in the coming decision rather than the curvature where it is: the
    command is held for a whole decision (0.2 s, 5 Hz), so a change of curvature (straight to full lock) is
    otherwise applied up to a decision late, and on a full-lock arc no steering is left to win the error back.
    """

    def __init__(self, env: Any, plan: PlannedPath, cruise_mps: float = 1.5, heading_gain: float = 2.0,
                 cross_gain: float = 1.0, preview: bool = True) -> None:
        self.e = env.unwrapped if hasattr(env, "unwrapped") else env
        self.preview_s = self.e.config.sim.decision_dt if preview else 0.0
        v = self.e.config.vehicle
        self.lr, self.wheelbase = v.rear_axle_to_cg_m, v.wheelbase_m
        self.max_steer = math.radians(v.max_steer_deg)
        self.cruise, self.heading_gain, self.cross_gain = cruise_mps, heading_gain, cross_gain
        segs: list[np.ndarray] = []  # per gear segment: (n, 4) x, y, yaw, steer
        self.revs: list[bool] = []
        cur: list[tuple[float, float, float]] = []
        cur_rev: bool | None = None
        for p in plan.poses:
            if cur_rev is not None and p[3] != cur_rev:
                segs.append(np.array(cur))
                self.revs.append(cur_rev)
                cur = [cur[-1]]
            cur.append(p[:3])
            cur_rev = p[3]
        if len(cur) > 1:
            segs.append(np.array(cur))
            self.revs.append(bool(cur_rev))
        self.tables = []
        for seg, rev in zip(segs, self.revs, strict=True):
            ds = np.hypot(np.diff(seg[:, 0]), np.diff(seg[:, 1])) * (-1.0 if rev else 1.0)
            dyaw = np.array([wrap_angle(b - a) for a, b in zip(seg[:-1, 2], seg[1:, 2], strict=True)])
            steer = np.arctan(self.wheelbase * np.divide(dyaw, ds, out=np.zeros_like(ds), where=np.abs(ds) > 1e-9))
            s_cum = np.r_[0.0, np.cumsum(np.abs(ds))]
            self.tables.append((np.c_[seg, np.r_[steer, steer[-1:] if len(steer) else [0.0]]], s_cum))
        self.seg_i, self.idx = 0, 0

    def action(self) -> np.ndarray | None:
        """The next decision's action, or None when the car stands still at the end of the path."""
        e = self.e
        while True:
            if not self.tables:
                return None
            x, y, yaw = e.sim.pose
            rx, ry = x - self.lr * math.cos(yaw), y - self.lr * math.sin(yaw)
            path, s_cum = self.tables[self.seg_i]
            rev = self.revs[self.seg_i]
            sign = -1.0 if rev else 1.0
            win = path[self.idx: self.idx + 40]
            self.idx += int(np.argmin(np.hypot(win[:, 0] - rx, win[:, 1] - ry)))
            px, py, pyaw, psteer = path[self.idx]
            remaining = s_cum[-1] - s_cum[self.idx]
            speed = e.sim.speed
            last_seg = self.seg_i == len(self.tables) - 1
            # Remaining distance past the nearest point (projection onto the path tangent).
            along = (rx - px) * math.cos(pyaw) + (ry - py) * math.sin(pyaw)
            remaining -= sign * along
            if remaining < 0.03:
                if abs(speed) < 0.05 and not last_seg:
                    self.seg_i, self.idx = self.seg_i + 1, 0
                    continue
                if abs(speed) < 0.05:
                    return None
                return e.drive_action(0.0, 0.0, 1.0, rev)
            if self.preview_s > 0.0:  # mean curvature over the coming decision's stretch of path
                j = int(np.searchsorted(s_cum, s_cum[self.idx] + max(abs(speed), 0.3) * self.preview_s))
                psteer = math.atan(float(np.tan(path[self.idx: max(j, self.idx + 1), 3]).mean()))
            d = -(rx - px) * math.sin(pyaw) + (ry - py) * math.cos(pyaw)  # left of the path > 0
            v_eff = sign * max(abs(speed), 0.3)
            yaw_des = pyaw - sign * math.atan(self.cross_gain * d / (abs(speed) + 0.5))
            yaw_rate = self.heading_gain * wrap_angle(yaw_des - yaw)
            delta = math.atan(math.tan(psteer) + self.wheelbase * yaw_rate / v_eff)
            v_ref = min(self.cruise, math.sqrt(2.0 * 0.8 * remaining) + 0.1)
            err = v_ref - abs(speed)
            thr = min(max(err * 1.5, 0.0), 1.0)
            brk = min(max(-err * 1.0, 0.0), 1.0)
            if (speed > 0.05 and rev) or (speed < -0.05 and not rev):
                thr, brk = 0.0, 1.0
            return e.drive_action(thr, max(-1.0, min(1.0, delta / self.max_steer)), brk, rev)


def follow_plan(env: Any, plan: PlannedPath, cruise_mps: float = 1.5, heading_gain: float = 2.0,
                cross_gain: float = 1.0, max_steps: int | None = None, stop_when_done: bool = False
                ) -> dict[str, Any]:
    """Drive the env along ``plan`` with a :class:`PathFollower`; returns the final step's info (the env's
    verdict). With ``stop_when_done`` it returns once the car stands at the path's end (else it holds still
    there until the env ends the episode)."""
    e = env.unwrapped if hasattr(env, "unwrapped") else env
    follower = PathFollower(env, plan, cruise_mps, heading_gain, cross_gain)
    hold = hold_action(env)
    info: dict[str, Any] = {}
    limit = max_steps or e.config.sim.max_episode_steps
    for _ in range(limit):
        action = follower.action()
        if action is None:
            if stop_when_done:
                return info
            action = hold
        _, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return info
    return info


class PlannerPolicy:
    """Plan-and-follow as a policy of the evaluation layer (``obs -> action``, with the recorder's ``reset``).

    Plans at an episode's first decision, follows the plan, and re-plans from where the car stopped if it is not
    parked yet, up to ``max_replans`` times; without a plan it holds still until the env ends the episode.
    ``stats`` holds the episode's planning statistics for :class:`toolkit.experiments.plan`'s rows.

    The follower cruises at ``cruise_mps``, or, with ``time_share``, faster where a plan would take more than
    that share of the episode's time left (up to the car's top speed): the obstacle field's 30-90 m paths at
    1.5 m/s need most of its 48 s (240 decisions at 5 Hz), the lots' paths far less. ``preview``: see
    :class:`PathFollower`.
    """

    def __init__(self, env: Any, planner: HybridAStarPlanner | None = None, max_replans: int = 2,
                 cruise_mps: float = 1.5, preview: bool = True, time_share: float | None = 0.5) -> None:
        e = env.unwrapped if hasattr(env, "unwrapped") else env
        self.env, self.planner = env, planner or HybridAStarPlanner(vehicle=e.config.vehicle)
        self._hold = hold_action(env)
        self.max_replans, self.cruise, self.preview, self.time_share = max_replans, cruise_mps, preview, time_share
        sim = e.config.sim
        self._episode_s, self._decision_s = sim.max_episode_steps * sim.decision_dt, sim.decision_dt
        self._top_speed = min(e.config.vehicle.max_speed_mps, e.config.vehicle.max_reverse_speed_mps)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Forget the last episode (the recorder calls it before each reset)."""
        self.follower: PathFollower | None = None
        self.done = False
        self.decisions = 0
        self.plans: list[PlannedPath] = []  # this episode's plans, in order (the figures draw them)
        self.stats: dict[str, Any] = {"plans": 0, "planning_time_s": 0.0, "plan_found": False,
                                      "first_plan_time_s": math.nan, "planned_length_m": math.nan,
                                      "planned_gear_changes": -1, "expansions": 0, "no_plan_reason": ""}

    def __call__(self, obs: Any) -> np.ndarray:
        """The next action."""
        self.decisions += 1
        while not self.done:
            if self.follower is None:
                plan = self.planner.plan(self.env)
                self.plans.append(plan)
                st = self.stats
                st["plans"] += 1
                st["planning_time_s"] += plan.plan_time_s
                st["expansions"] += plan.expansions
                if st["plans"] == 1:
                    st.update(plan_found=plan.found, first_plan_time_s=plan.plan_time_s,
                              planned_length_m=plan.length_m if plan.found else math.nan,
                              planned_gear_changes=plan.gear_changes if plan.found else -1)
                if not plan.found:
                    st["no_plan_reason"] = plan.reason
                    self.done = True
                    break
                self.follower = PathFollower(self.env, plan, self.cruise_for(plan), preview=self.preview)
            action = self.follower.action()
            if action is not None:
                return action
            self.follower = None  # stopped at the path's end, not parked: re-plan from here, if allowed
            if self.stats["plans"] > self.max_replans:
                self.done = True
        return self._hold

    def cruise_for(self, plan: PlannedPath) -> float:
        """The cruise speed [m/s] to follow ``plan`` at (class docstring), from this decision on."""
        left_s = self._episode_s - (self.decisions - 1) * self._decision_s
        if not self.time_share or left_s <= 0.0:
            return self.cruise
        return min(max(self.cruise, plan.length_m / (self.time_share * left_s)), self._top_speed)


def plan_and_park(env: Any, planner: HybridAStarPlanner | None = None, max_replans: int = 2,
                  cruise_mps: float = 1.5, preview: bool = True, time_share: float | None = 0.5) -> dict[str, Any]:
    """Plan, follow, and re-plan from where the car stopped if it is not parked yet (up to ``max_replans``).

    Returns the env's final info plus ``plans`` (planning calls), ``plan_time_s`` (total) and
    ``plan_found`` (whether the first plan was found). ``max_replans=0`` is the thesis's open-loop setting
    (plan once, follow once); the follower's settings as :class:`PlannerPolicy`'s.
    """
    policy = PlannerPolicy(env, planner, max_replans, cruise_mps, preview, time_share)
    info: dict[str, Any] = {}
    while True:
        _, _, terminated, truncated, info = env.step(policy(None))
        if terminated or truncated:
            break
    st = policy.stats
    return {**info, "plans": st["plans"], "plan_time_s": st["planning_time_s"], "plan_found": st["plan_found"]}
