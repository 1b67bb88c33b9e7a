"""Hybrid A* plan-and-follow success rates on the parking envs (the §4.1 Table 4.4 comparison baseline).

    python -m parking.planning.evaluate --episodes 20 --json results/parking/hybrid_astar/hybrid_astar_eval.json
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from parking.layouts import LAYOUT_NAMES, layout
from parking.planning.hybrid_astar import HybridAStarPlanner, plan_and_park


def evaluate(layouts: tuple[str, ...] = LAYOUT_NAMES, episodes: int = 20,
             replans: tuple[int, ...] = (0, 2), phase: int = 3) -> list[dict[str, Any]]:
    """Success rates of plan-and-follow over seeds 0..episodes-1 per layout and re-plan budget."""
    planner = HybridAStarPlanner()
    rows = []
    for name in layouts:
        env = gym.make(layout(name).env_id, phase=phase)
        for rp in replans:
            res = []
            for seed in range(episodes):
                env.reset(seed=seed)
                res.append(plan_and_park(env, planner, max_replans=rp))
            rows.append({
                "layout": name, "max_replans": rp, "episodes": episodes,
                "plan_found_rate": float(np.mean([r["plan_found"] for r in res])),
                "success_rate": float(np.mean([r["success"] for r in res])),
                "collision_rate": float(np.mean([r["collision"] for r in res])),
                "mean_plan_time_s": float(np.mean([r["plan_time_s"] for r in res])),
                "mean_gear_changes_success": float(np.mean([r["gear_changes"] for r in res if r["success"]]
                                                           or [math.nan])),
            })
            print(rows[-1], flush=True)
    return rows


def main(argv: list[str] | None = None) -> None:
    """CLI entry point."""
    ap = argparse.ArgumentParser(description="Hybrid A* plan-and-follow success rates on the parking envs")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    out = evaluate(episodes=a.episodes)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
