"""Hybrid A* parking planner and a pure-pursuit follower: the classical baseline of thesis §4.1 (Table 4.4).

The thesis compared its DRL agent with a Unity Hybrid A* (25 cm cells, steering {-30°, 0°, 30°}, a safety
margin around obstacles): 100% of plans found, 85% reached when the path was followed. This is the same idea
on the pymunk lots:

* search state: rear-axle pose (x, y, yaw), continuous, closed per (xy cell, yaw bin);
* motion primitives: arcs of ``step_m`` with steering {-30°, 0°, +30°} (§4.1), forward and reverse;
* cost: length (reverse weighted), gear-change and steering penalties;
* heuristic: max(Euclidean, 2D Dijkstra through free space) from the goal;
* goal: a Reeds-Shepp shot to the slot pose (nose-in or tail-in) from nodes near the goal;
* collisions: the car outline (sampled every 10 cm, inflated by ``safety_margin_m``) against an exact
  distance field of walls and parked cars.

The path is then driven in the env by :func:`follow_plan` (pure pursuit on the rear axle, one gear segment
at a time, stopping to change gear), so success is measured by the env's own rules.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from parking.config import VehicleConfig
from parking.distance_field import DistanceField
from parking.geometry import wrap_angle
from parking.guidance import grid_dijkstra
from parking.planning.reeds_shepp import RSPath, integrate, shortest_paths


@dataclass(frozen=True)
class HybridAStarConfig:
    """Planner settings."""

    xy_resolution_m: float = 0.5  # closed-set cell; the thesis's Unity planner used 0.25 m (§4.1)
    yaw_bins: int = 72  # 5° heading bins
    step_m: float = 1.0  # primitive arc length: longer than a cell diagonal so each expansion leaves its cell
    steer_deg: tuple[float, ...] = (-30.0, 0.0, 30.0)  # §4.1: three steering angles
    sample_m: float = 0.25  # collision samples along a primitive
    safety_margin_m: float = 0.15  # clearance kept to walls and cars (§4.1's "safety margin")
    field_resolution_m: float = 0.1  # distance-field cell
    reverse_cost: float = 1.5  # cost multiplier per metre driven backwards
    gear_change_cost: float = 3.0  # [m-equivalent] per forward/reverse switch
    steer_cost: float = 0.2  # per primitive with non-zero steering
    steer_change_cost: float = 0.2  # per change of steering between primitives
    shot_distance_m: float = 15.0  # try the Reeds-Shepp goal shot from nodes this close (heuristic) ...
    shot_every: int = 5  # ... on every n-th such expansion
    heuristic_weight: float = 2.0  # weighted A*: faster, paths at most this factor above optimal
    outline_spacing_m: float = 0.2  # car outline samples; clearance grows by half of it
    # The goal pose is the slot centre moved this far towards the opening (comb slots only): a 4.90 m car in
    # a 5.00 m slot is 5 cm from a wall or the NPV behind, closer than any margin; the env's success window
    # (0.25 m margin) still holds.
    goal_shift_m: float = 0.25
    max_expansions: int = 40_000
    time_limit_s: float = 20.0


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


class HybridAStarPlanner:
    """Plans from the ego's pose into the target slot of a :class:`parking.env.ParkingEnv` scene."""

    def __init__(self, config: HybridAStarConfig | None = None, vehicle: VehicleConfig | None = None) -> None:
        self.cfg = config or HybridAStarConfig()
        self.vehicle = vehicle or VehicleConfig()
        v = self.vehicle
        self.lr = v.rear_axle_to_cg_m
        self.radius = v.wheelbase_m / math.tan(math.radians(v.max_steer_deg))  # rear-axle turning radius
        # Car outline relative to the rear axle, sampled every 10 cm.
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
        self._prims: list[tuple[float, float, np.ndarray]] = []
        for direction in (1.0, -1.0):
            for steer in self.cfg.steer_deg:
                kind = "S" if steer == 0 else ("L" if steer > 0 else "R")
                radius = self.vehicle.wheelbase_m / math.tan(math.radians(abs(steer))) if steer else 1.0
                path = RSPath(((kind, direction * self.cfg.step_m),))
                rel = integrate((0.0, 0.0, 0.0), path, radius, self.cfg.sample_m)[1:]
                self._prims.append((steer, direction, np.array([(p[0], p[1], p[2]) for p in rel])))
        self._rel = np.stack([r for _, _, r in self._prims])

    # ------------------------------------------------------------------------------------------ collision
    def _free(self, field_: DistanceField, poses: np.ndarray) -> np.ndarray:
        """Collision-free mask for rear-axle poses (N, 3)."""
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        ox, oy = self._outline[:, 0][None, :], self._outline[:, 1][None, :]
        pts = np.stack([poses[:, 0:1] + c * ox - s * oy, poses[:, 1:2] + s * ox + c * oy], axis=2)
        return field_.lookup(pts).min(axis=1) > self._clearance

    def _heuristic_grid(self, field_: DistanceField, goal_xy: tuple[float, float], width: float,
                        height: float) -> tuple[np.ndarray, float]:
        """2D Dijkstra distance from the goal through cells a car-wide disc fits in."""
        res = self.cfg.xy_resolution_m
        nx, ny = int(math.ceil(width / res)), int(math.ceil(height / res))
        xs = (np.arange(nx) + 0.5) * res
        ys = (np.arange(ny) + 0.5) * res
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        free = field_.lookup(np.stack([gx, gy], axis=2)) > 0.5 * self.vehicle.width_m * 0.8
        sx = min(max(int(goal_xy[0] / res), 0), nx - 1)
        sy = min(max(int(goal_xy[1] / res), 0), ny - 1)
        dist, _ = grid_dijkstra(free, (sx, sy), res)
        return dist.reshape(nx, ny), res

    # --------------------------------------------------------------------------------------------- search
    def plan(self, env: Any) -> PlannedPath:
        """Plan for the env's current episode (call after ``reset``)."""
        e = env.unwrapped if hasattr(env, "unwrapped") else env
        cfg = self.cfg
        t0 = time.perf_counter()
        g = e.geometry
        field_ = DistanceField(e.npv_polygons, g.width_m, g.height_m, cfg.field_resolution_m)
        x, y, yaw = e.sim.pose
        start = (x - self.lr * math.cos(yaw), y - self.lr * math.sin(yaw), yaw)
        slot = e.target
        goal_yaws = [slot.yaw] + ([slot.yaw + math.pi] if e.rules.heading_symmetric_slot else [])
        shift = cfg.goal_shift_m if g.name != "parallel" else 0.0
        gcx, gcy = slot.cx - shift * math.cos(slot.yaw), slot.cy - shift * math.sin(slot.yaw)
        goals = [(gcx - self.lr * math.cos(a), gcy - self.lr * math.sin(a), a) for a in goal_yaws]
        hgrid, hres = self._heuristic_grid(field_, (slot.cx, slot.cy), g.width_m, g.height_m)

        def h(px: float, py: float) -> float:
            i, j = int(px / hres), int(py / hres)
            hd = hgrid[i, j] if 0 <= i < hgrid.shape[0] and 0 <= j < hgrid.shape[1] else math.inf
            return max(min(math.hypot(px - gx, py - gy) for gx, gy, _ in goals), hd)

        def key(px: float, py: float, pyaw: float) -> tuple[int, int, int]:
            return (int(px // cfg.xy_resolution_m), int(py // cfg.xy_resolution_m),
                    int((pyaw % (2 * math.pi)) / (2 * math.pi) * cfg.yaw_bins) % cfg.yaw_bins)

        nodes: list[tuple[float, float, float, float, int, float, float]] = []  # x, y, yaw, g, parent, steer, dir
        nodes.append((*start, 0.0, -1, 0.0, 0.0))
        best: dict[tuple[int, int, int], float] = {key(*start): 0.0}
        w_h = cfg.heuristic_weight
        heap = [(w_h * h(start[0], start[1]), 0, 0)]
        near = 0
        counter = 1
        expansions = 0
        shot: list[tuple[float, float, float, bool]] | None = None
        end_node = -1
        while heap and expansions < cfg.max_expansions and time.perf_counter() - t0 < cfg.time_limit_s:
            f, _, ni = heapq.heappop(heap)
            nx_, ny_, nyaw, ng, _, nsteer, ndir = nodes[ni]
            if ng > best.get(key(nx_, ny_, nyaw), math.inf) + 1e-9:
                continue
            expansions += 1
            if (f - ng) / w_h < cfg.shot_distance_m:
                near += 1
                if near % cfg.shot_every == 1 or cfg.shot_every == 1:
                    shot = self._goal_shot(field_, (nx_, ny_, nyaw), goals)
                    if shot is not None:
                        end_node = ni
                        break
            c, s = math.cos(nyaw), math.sin(nyaw)
            rel = self._rel  # (P, S, 3) all primitives' samples
            poses = np.empty_like(rel)
            poses[..., 0] = nx_ + c * rel[..., 0] - s * rel[..., 1]
            poses[..., 1] = ny_ + s * rel[..., 0] + c * rel[..., 1]
            poses[..., 2] = nyaw + rel[..., 2]
            ok = self._free(field_, poses.reshape(-1, 3)).reshape(rel.shape[:2]).all(axis=1)
            for (steer, direction, _), free, end in zip(self._prims, ok, poses[:, -1], strict=True):
                if not free:
                    continue
                cx, cy, cyaw = float(end[0]), float(end[1]), float(end[2])
                cost = cfg.step_m * (1.0 if direction > 0 else cfg.reverse_cost)
                if ndir and direction != ndir:
                    cost += cfg.gear_change_cost
                if steer:
                    cost += cfg.steer_cost
                if ni and steer != nsteer:
                    cost += cfg.steer_change_cost
                cg = ng + cost
                k = key(cx, cy, cyaw)
                if cg < best.get(k, math.inf):
                    best[k] = cg
                    nodes.append((cx, cy, cyaw, cg, ni, steer, direction))
                    heapq.heappush(heap, (cg + w_h * h(cx, cy), counter, len(nodes) - 1))
                    counter += 1
        dt = time.perf_counter() - t0
        if shot is None:
            return PlannedPath([], False, expansions, dt, info={"nodes": len(nodes)})
        chain = []
        i = end_node
        while i >= 0:
            chain.append(i)
            i = nodes[i][4]
        chain.reverse()
        poses: list[tuple[float, float, float, bool]] = [(start[0], start[1], start[2], False)]
        for a, b in zip(chain, chain[1:], strict=False):
            steer, direction = nodes[b][5], nodes[b][6]
            kind = "S" if steer == 0 else ("L" if steer > 0 else "R")
            radius = self.vehicle.wheelbase_m / math.tan(math.radians(abs(steer))) if steer else 1.0
            seg = integrate(nodes[a][:3], RSPath(((kind, direction * cfg.step_m),)), radius, 0.1)[1:]
            poses.extend(seg)
        poses.extend(shot[1:])
        if len(poses) > 1:
            poses[0] = (*poses[0][:3], poses[1][3])
        length = sum(math.hypot(q[0] - p[0], q[1] - p[1]) for p, q in zip(poses, poses[1:], strict=False))
        changes = sum(1 for p, q in zip(poses[1:], poses[2:], strict=False) if p[3] != q[3])
        return PlannedPath(poses, True, expansions, dt, length, changes, {"nodes": len(nodes)})

    def _goal_shot(self, field_: DistanceField, pose: tuple[float, float, float],
                   goals: list[tuple[float, float, float]]) -> list[tuple[float, float, float, bool]] | None:
        cands: list[RSPath] = []
        for goal in goals:
            cands.extend(shortest_paths(pose, goal, self.radius))
        cands.sort(key=lambda p: p.length + self.cfg.gear_change_cost * sum(
            1 for a, b in zip(p.segments, p.segments[1:], strict=False) if (a[1] < 0) != (b[1] < 0)))
        for path in cands[:4]:
            pts = integrate(pose, path, self.radius, 0.1)
            arr = np.array([(p[0], p[1], p[2]) for p in pts])
            if self._free(field_, arr[::5]).all() and self._free(field_, arr).all():  # coarse pass first
                return pts
        return None


def follow_plan(env: Any, plan: PlannedPath, cruise_mps: float = 1.5, heading_gain: float = 2.0,
                cross_gain: float = 1.0, max_steps: int | None = None, stop_when_done: bool = False
                ) -> dict[str, Any]:
    """Drive the env along ``plan``, one gear segment at a time, stopping to change gear.

    With ``stop_when_done`` it returns once the car stands at the path's end (else it holds still there
    until the env ends the episode).

    Steering = the plan's own steering (feed-forward, recovered from the path's curvature) plus feedback on
    heading and cross-track error at the rear axle (position-only pure pursuit cannot execute the short
    turning-on-the-spot segments parking paths end with). Returns the final step's info: the env's verdict.
    """
    e = env.unwrapped if hasattr(env, "unwrapped") else env
    v = e.config.vehicle
    lr, wheelbase = v.rear_axle_to_cg_m, v.wheelbase_m
    max_steer = math.radians(v.max_steer_deg)
    segs: list[np.ndarray] = []  # per gear segment: (n, 4) x, y, yaw, steer
    revs: list[bool] = []
    cur: list[tuple[float, float, float]] = []
    cur_rev: bool | None = None
    for p in plan.poses:
        if cur_rev is not None and p[3] != cur_rev:
            segs.append(np.array(cur))
            revs.append(cur_rev)
            cur = [cur[-1]]
        cur.append(p[:3])
        cur_rev = p[3]
    if len(cur) > 1:
        segs.append(np.array(cur))
        revs.append(bool(cur_rev))
    tables = []
    for seg, rev in zip(segs, revs, strict=True):
        ds = np.hypot(np.diff(seg[:, 0]), np.diff(seg[:, 1])) * (-1.0 if rev else 1.0)
        dyaw = np.array([wrap_angle(b - a) for a, b in zip(seg[:-1, 2], seg[1:, 2], strict=True)])
        steer = np.arctan(wheelbase * np.divide(dyaw, ds, out=np.zeros_like(ds), where=np.abs(ds) > 1e-9))
        s_cum = np.r_[0.0, np.cumsum(np.abs(ds))]
        tables.append((np.c_[seg, np.r_[steer, steer[-1:] if len(steer) else [0.0]]], s_cum))
    info: dict[str, Any] = {}
    seg_i, idx = 0, 0
    limit = max_steps or e.config.sim.max_episode_steps
    steps = 0
    while steps < limit:
        x, y, yaw = e.sim.pose
        rx, ry = x - lr * math.cos(yaw), y - lr * math.sin(yaw)
        path, s_cum = tables[seg_i]
        rev = revs[seg_i]
        sign = -1.0 if rev else 1.0
        win = path[idx: idx + 40]
        idx += int(np.argmin(np.hypot(win[:, 0] - rx, win[:, 1] - ry)))
        px, py, pyaw, psteer = path[idx]
        remaining = s_cum[-1] - s_cum[idx]
        speed = e.sim.speed
        last_seg = seg_i == len(tables) - 1
        # Remaining distance past the nearest point (projection onto the path tangent).
        along = (rx - px) * math.cos(pyaw) + (ry - py) * math.sin(pyaw)
        remaining -= sign * along
        if remaining < 0.03:
            if abs(speed) < 0.05 and not last_seg:
                seg_i, idx = seg_i + 1, 0
                continue
            if abs(speed) < 0.05 and stop_when_done:
                return info
            action = np.array([-1.0, 0.0, 1.0, 1.0 if rev else -1.0], dtype=np.float32)
        else:
            d = -(rx - px) * math.sin(pyaw) + (ry - py) * math.cos(pyaw)  # left of the path > 0
            v_eff = sign * max(abs(speed), 0.3)
            yaw_des = pyaw - sign * math.atan(cross_gain * d / (abs(speed) + 0.5))
            yaw_rate = heading_gain * wrap_angle(yaw_des - yaw)
            delta = math.atan(math.tan(psteer) + wheelbase * yaw_rate / v_eff)
            v_ref = min(cruise_mps, math.sqrt(2.0 * 0.8 * remaining) + 0.1)
            err = v_ref - abs(speed)
            thr = min(max(err * 1.5, 0.0), 1.0)
            brk = min(max(-err * 1.0, 0.0), 1.0)
            if (speed > 0.05 and rev) or (speed < -0.05 and not rev):
                thr, brk = 0.0, 1.0
            action = np.array([thr if thr > 0 else -1.0, max(-1.0, min(1.0, delta / max_steer)),
                               brk if brk > 0 else -1.0, 1.0 if rev else -1.0], dtype=np.float32)
        _, _, terminated, truncated, info = env.step(action)
        steps += 1
        if terminated or truncated:
            return info
    return info


def plan_and_park(env: Any, planner: HybridAStarPlanner | None = None, max_replans: int = 2,
                  cruise_mps: float = 1.5) -> dict[str, Any]:
    """Plan, follow, and re-plan from where the car stopped if it is not parked yet (up to ``max_replans``).

    Returns the env's final info plus ``plans`` (planning calls), ``plan_time_s`` (total) and
    ``plan_found`` (whether the first plan was found). ``max_replans=0`` is the thesis's open-loop setting
    (plan once, follow once).
    """
    planner = planner or HybridAStarPlanner()
    e = env.unwrapped if hasattr(env, "unwrapped") else env
    info: dict[str, Any] = {}
    total_t, plans, first_found = 0.0, 0, False
    for attempt in range(max_replans + 1):
        plan = planner.plan(env)
        plans += 1
        total_t += plan.plan_time_s
        if attempt == 0:
            first_found = plan.found
        if not plan.found:
            break
        remaining = e.config.sim.max_episode_steps - e._steps
        if attempt < max_replans:
            # Leave the episode running after an unsuccessful follow so a new plan can be tried.
            info = _follow_until_stop(env, plan, cruise_mps, remaining)
        else:
            info = follow_plan(env, plan, cruise_mps=cruise_mps, max_steps=remaining)
        if "termination_reason" in info:
            break
    if "termination_reason" not in info:  # no plan / stopped short: idle until the env's own verdict
        while True:
            _, _, terminated, truncated, info = env.step(np.array([-1.0, 0.0, 1.0, -1.0], dtype=np.float32))
            if terminated or truncated:
                break
    return {**info, "plans": plans, "plan_time_s": total_t, "plan_found": first_found}


def _follow_until_stop(env: Any, plan: PlannedPath, cruise_mps: float, remaining: int) -> dict[str, Any]:
    """follow_plan that returns as soon as the car stands still at the end of the path."""
    return follow_plan(env, plan, cruise_mps=cruise_mps, max_steps=remaining, stop_when_done=True)

