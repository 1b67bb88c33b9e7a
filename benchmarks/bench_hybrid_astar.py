"""Hybrid A* benchmarks: the cell-size Pareto sweep (success against planning time) and our Reeds-Shepp
against ``rsplan`` (issue 35).

    nice -n 15 python benchmarks/bench_hybrid_astar.py sweep --episodes 50 --json runs/bench/hybrid_astar_sweep.json
    nice -n 15 python benchmarks/bench_hybrid_astar.py rs --pairs 10000
    nice -n 10 python benchmarks/bench_hybrid_astar.py first --layout parallel --episodes 300 --json a.json
    nice -n 10 python benchmarks/bench_hybrid_astar.py first --layout parallel --episodes 300 --compare a.json

``sweep`` plays plan-and-follow (<= 2 re-plans) on the learned agent's evaluation seeds (1000000 + i) per
layout and cell; ``rs`` compares shortest lengths and time per pair on random pose pairs; ``first`` plans the
first plan of each evaluation seed only (no following) and records its time, expansions, goal shots and a
checksum of its poses, so two checkouts' plans can be compared seed by seed (``--compare``: how many differ).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

CELLS = (0.25, 0.5, 1.0, 1.2)  # issue 35's sweep; 0.25 m is the thesis's Unity planner (§4.1)
EVAL_BASE_SEED = 1_000_000  # toolkit.experiments.common.EVAL_BASE_SEED
TURN_RADIUS_M = 5.07  # the ego's rear-axle turning radius (2.928 m / tan 30°, parking.config.VehicleConfig)


def sweep(layouts: list[str], cells: list[float], episodes: int) -> list[dict[str, Any]]:
    """Success rate and first-plan time percentiles per (layout, cell)."""
    from dataclasses import replace

    import gymnasium as gym

    import parking
    from parking.planning import HybridAStarConfig, HybridAStarPlanner, PlannerPolicy

    rows = []
    for layout in layouts:
        env = gym.make(parking.env_id_of(layout))
        for cell in cells:
            planner = HybridAStarPlanner(replace(HybridAStarConfig(), xy_resolution_m=cell))
            planner.rs_table()
            policy = PlannerPolicy(env, planner, max_replans=2)
            ok, times, found = [], [], []
            for i in range(episodes):
                policy.reset()
                obs, _ = env.reset(seed=EVAL_BASE_SEED + i)
                while True:
                    obs, _, terminated, truncated, info = env.step(policy(obs))
                    if terminated or truncated:
                        break
                ok.append(bool(info["success"]))
                times.append(policy.stats["first_plan_time_s"])
                found.append(bool(policy.stats["plan_found"]))
            t = np.array(times)
            rows.append({"layout": layout, "cell_m": cell, "episodes": episodes,
                         "success_pct": 100 * float(np.mean(ok)), "plan_found_pct": 100 * float(np.mean(found)),
                         "plan_time_median_s": float(np.median(t)), "plan_time_p99_s": float(np.percentile(t, 99)),
                         "plan_time_max_s": float(t.max())})
            print(json.dumps(rows[-1]), flush=True)
        env.close()
    return rows


def first_plans(layout: str, episodes: int) -> list[dict[str, Any]]:
    """Each evaluation seed's first plan: time [s], expansions, goal shots, length, reason, pose checksum."""
    import gymnasium as gym

    import parking
    from parking.planning import HybridAStarPlanner

    env = gym.make(parking.env_id_of(layout))
    planner = HybridAStarPlanner(vehicle=env.unwrapped.config.vehicle)
    planner.rs_table()
    rows = []
    for i in range(episodes):
        env.reset(seed=EVAL_BASE_SEED + i)
        p = planner.plan(env)
        poses = np.array([q[:3] for q in p.poses]) if p.poses else np.zeros((0, 3))
        rows.append({"seed": EVAL_BASE_SEED + i, "time_s": p.plan_time_s, "expansions": p.expansions,
                     "shots": p.info.get("shots", 0), "length_m": round(p.length_m, 6), "reason": p.reason,
                     "poses": len(p.poses), "checksum": float(np.round(poses, 9).sum())})
    env.close()
    return rows


def first_summary(rows: list[dict[str, Any]], other: list[dict[str, Any]] | None) -> dict[str, Any]:
    """Time percentiles and totals of ``first_plans`` rows; with ``other``, how many seeds' plans differ."""
    t = np.array([r["time_s"] for r in rows])
    out: dict[str, Any] = {"episodes": len(rows), "median_s": float(np.median(t)), "p90_s": float(np.percentile(t, 90)),
                           "p99_s": float(np.percentile(t, 99)), "max_s": float(t.max()), "sum_s": float(t.sum()),
                           "expansions": sum(r["expansions"] for r in rows), "shots": sum(r["shots"] for r in rows)}
    if other is not None:
        keys = ("expansions", "shots", "length_m", "reason", "poses", "checksum")
        out["plans_differ"] = sum(any(a[k] != b[k] for k in keys) for a, b in zip(rows, other, strict=True))
    return out


def rs_compare(pairs: int, seed: int = 0) -> dict[str, Any]:
    """Max length difference and time per pair: ours (numpy batch and scalar) against rsplan."""
    from rsplan import planner as rsp

    from parking.planning.reeds_shepp import shortest_length, shortest_lengths

    rng = np.random.default_rng(seed)
    start = np.c_[rng.uniform(-10, 10, (pairs, 2)), rng.uniform(-math.pi, math.pi, pairs)]
    goal = np.c_[rng.uniform(-10, 10, (pairs, 2)), rng.uniform(-math.pi, math.pi, pairs)]
    t0 = time.perf_counter()
    batch = shortest_lengths(start, goal, TURN_RADIUS_M)
    t_batch = time.perf_counter() - t0
    t0 = time.perf_counter()
    scalar = np.array([shortest_length(tuple(a), tuple(b), TURN_RADIUS_M) for a, b in zip(start, goal, strict=True)])
    t_scalar = time.perf_counter() - t0
    t0 = time.perf_counter()
    # rsplan's path() also samples the waypoints; its candidate solver alone is the fair length-only comparison
    lib = np.array([min(p.total_length for p in rsp._solve_path(tuple(a), tuple(b), TURN_RADIUS_M, 0.5))
                    for a, b in zip(start, goal, strict=True)])
    t_lib = time.perf_counter() - t0
    return {"pairs": pairs, "max_abs_diff_m": float(np.abs(batch - lib).max()),
            "max_abs_diff_scalar_m": float(np.abs(scalar - lib).max()),
            "ours_numpy_us_per_pair": 1e6 * t_batch / pairs, "ours_scalar_us_per_pair": 1e6 * t_scalar / pairs,
            "rsplan_us_per_pair": 1e6 * t_lib / pairs}


def main() -> None:
    """CLI entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    sw = sub.add_parser("sweep")
    sw.add_argument("--layouts", nargs="+", default=["perpendicular", "skewed", "parallel"])
    sw.add_argument("--cells", nargs="+", type=float, default=list(CELLS))
    sw.add_argument("--episodes", type=int, default=50)
    sw.add_argument("--json", type=Path)
    rs = sub.add_parser("rs")
    rs.add_argument("--pairs", type=int, default=10_000)
    rs.add_argument("--json", type=Path)
    fp = sub.add_parser("first")
    fp.add_argument("--layout", default="parallel")
    fp.add_argument("--episodes", type=int, default=300)
    fp.add_argument("--json", type=Path, help="write the per-seed rows here")
    fp.add_argument("--compare", type=Path, help="per-seed rows of another checkout to compare the plans with")
    a = ap.parse_args()
    if a.what == "first":
        rows = first_plans(a.layout, a.episodes)
        other = json.loads(a.compare.read_text()) if a.compare else None
        print(json.dumps(first_summary(rows, other), indent=2))
        if a.json:
            a.json.parent.mkdir(parents=True, exist_ok=True)
            a.json.write_text(json.dumps(rows) + "\n")
        return
    out: Any = sweep(a.layouts, a.cells, a.episodes) if a.what == "sweep" else rs_compare(a.pairs)
    print(json.dumps(out, indent=2))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
