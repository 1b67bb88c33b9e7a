"""Env steps per second of the pymunk parking layouts next to highway-env's parking env, in one run.

Random actions (drawn up front, the same way for every env, so the policy costs nothing), single process,
episode resets included in the timing. Prints a table and the ratio of each layout to highway-env.

    python benchmarks/bench_parking.py                 # ~5 s per parking layout, ~10 s for highway-env
    python benchmarks/bench_parking.py --json results/benchmarks/parking.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import parking

HIGHWAY_IDS = ("parking-parked-v0", "parking-v0")  # parked-vehicle variant first; fallback if absent


def steps_per_second(env: gym.Env, seconds: float, seed: int = 0) -> tuple[float, int, int]:
    """Step ``env`` with uniform random actions for ~``seconds``; returns (steps/s, steps, episodes)."""
    rng = np.random.default_rng(seed)
    space = env.action_space
    actions = rng.uniform(space.low, space.high, size=(4096, *space.shape)).astype(space.dtype)
    env.reset(seed=seed)
    steps = episodes = 0
    t0 = time.perf_counter()
    deadline = t0 + seconds
    while time.perf_counter() < deadline:
        for a in actions[steps % 4096:][:64]:  # check the clock every 64 steps
            _, _, terminated, truncated, _ = env.step(a)
            steps += 1
            if terminated or truncated:
                episodes += 1
                env.reset()
    return steps / (time.perf_counter() - t0), steps, episodes


def make_highway() -> tuple[gym.Env | None, str]:
    """highway-env's parking with parked cars (or plain parking-v0 with parked vehicles configured)."""
    try:
        import highway_env  # noqa: F401  (registers the ids)
    except ImportError:
        return None, "highway-env not installed"
    if HIGHWAY_IDS[0] in gym.registry:
        return gym.make(HIGHWAY_IDS[0]), HIGHWAY_IDS[0]
    env = gym.make(HIGHWAY_IDS[1])
    env.unwrapped.configure({"vehicles_count": 10})
    return env, f"{HIGHWAY_IDS[1]} (vehicles_count=10: {HIGHWAY_IDS[0]} missing)"


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the benchmark and print/return the results."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="timing budget per parking layout [s]")
    ap.add_argument("--highway-seconds", type=float, default=10.0, help="timing budget for highway-env [s]")
    ap.add_argument("--phase", type=int, default=3, help="curriculum phase of the parking envs (3 = NPVs)")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = ap.parse_args(argv)

    results: dict[str, Any] = {"python": platform.python_version(), "machine": platform.processor() or
                               platform.machine(), "cpus": os.cpu_count(), "phase": args.phase,
                               "load_avg_1min_before": os.getloadavg()[0], "envs": {}}
    hw_env, hw_name = make_highway()
    hw_rate = None
    if hw_env is not None:
        hw_rate, n, eps = steps_per_second(hw_env, args.highway_seconds)
        results["envs"][hw_name] = {"steps_per_s": hw_rate, "steps": n, "episodes": eps}
        hw_env.close()
    for layout, env_id in parking.ENV_IDS.items():
        env = gym.make(env_id, phase=args.phase)
        rate, n, eps = steps_per_second(env, args.seconds)
        results["envs"][env_id] = {"steps_per_s": rate, "steps": n, "episodes": eps, "layout": layout,
                                   "ratio_to_highway_env": rate / hw_rate if hw_rate else None}
        env.close()

    results["load_avg_1min_after"] = os.getloadavg()[0]
    print(f"load average (1 min) before/after: {results['load_avg_1min_before']:.1f} / "
          f"{results['load_avg_1min_after']:.1f} on {os.cpu_count()} CPUs (other jobs share them)")
    print(f"{'env':34s} {'steps/s':>10s} {'steps':>8s} {'episodes':>9s} {'x highway-env':>14s}")
    for name, r in results["envs"].items():
        ratio = r.get("ratio_to_highway_env")
        print(f"{name:34s} {r['steps_per_s']:10.0f} {r['steps']:8d} {r['episodes']:9d} "
              f"{'' if ratio is None else f'{ratio:13.0f}x':>14s}")
    if hw_rate is None:
        print(f"highway-env reference missing: {hw_name}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
