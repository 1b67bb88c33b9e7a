"""Decision steps/s and resets/s of toolkit/Highway-v0 next to highway-env's highway-v0, in one run.

Both run random actions, single process, configured alike (3 lanes, 18 vehicles, 5 Hz simulation,
1 Hz policy, kinematic 7×5 observation, 60 s episodes). A third line steps bare libsumo on the same
traffic (5 simulation steps per decision, every vehicle's position, speed, lateral speed and lane read
each step): the simulator's own limit. Ratios, not absolute rates, are the result: machines are noisy.

    python benchmarks/bench_highway.py [--seconds 20] [--json results/benchmarks/highway.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import toolkit.highway  # noqa: F401  (registers toolkit/Highway-v0)
from toolkit.highway.simulation import fast


def run_env(env: gym.Env, seconds: float, seed: int = 0) -> dict[str, float]:
    """Random actions until ``seconds`` of stepping; steps and resets timed separately."""
    rng = np.random.default_rng(seed)
    n_actions = env.action_space.n
    steps = resets = 0
    t_step = t_reset = 0.0
    episode = 0
    while t_step + t_reset < seconds:
        t0 = time.perf_counter()
        env.reset(seed=seed + episode)
        t_reset += time.perf_counter() - t0
        resets += 1
        episode += 1
        done = False
        t0 = time.perf_counter()
        while not done:
            _, _, terminated, truncated, _ = env.step(int(rng.integers(n_actions)))
            steps += 1
            done = terminated or truncated
        t_step += time.perf_counter() - t0
    return {"decisions_per_s": steps / t_step, "resets_per_s": resets / t_reset, "decisions": steps}


def run_bare_libsumo(env: gym.Env, seconds: float, substeps: int = 5, decisions: int = 60) -> dict[str, float]:
    """The same traffic (reset by the env), stepped by libsumo alone with every state read each step."""
    steps = 0
    elapsed = 0.0
    episode = 0
    get = (fast.vehicle_getPosition, fast.vehicle_getSpeed, fast.vehicle_getLateralSpeed, fast.vehicle_getLaneIndex)
    while elapsed < seconds:
        env.reset(seed=episode)
        episode += 1
        t0 = time.perf_counter()
        for _ in range(decisions * substeps):
            fast.simulation_step(0.0)
            for vid in fast.vehicle_getIDList():
                for getter in get:
                    getter(vid)
        elapsed += time.perf_counter() - t0
        steps += decisions
    return {"decisions_per_s": steps / elapsed, "us_per_sim_step": elapsed / (steps * substeps) * 1e6}


def highway_env_alike() -> gym.Env:
    import highway_env  # noqa: F401

    return gym.make(
        "highway-v0",
        config={
            "lanes_count": 3,
            "vehicles_count": 10,  # Table 3.2, as the toolkit env's default
            "simulation_frequency": 5,
            "policy_frequency": 1,
            "duration": 60,
            "observation": {
                "type": "Kinematics",
                "vehicles_count": 7,
                "features": ["presence", "x", "y", "vx", "vy"],
            },
        },
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=20.0, help="stepping time per contender")
    parser.add_argument("--json", type=Path, help="also write the numbers here")
    args = parser.parse_args()

    ours = gym.make("toolkit/Highway-v0")
    toolkit_rate = run_env(ours, args.seconds)
    bare = run_bare_libsumo(ours.unwrapped, args.seconds)
    ours.close()
    peer = highway_env_alike()
    peer_rate = run_env(peer, args.seconds)
    peer.close()

    result = {
        "toolkit": toolkit_rate,
        "bare_libsumo": bare,
        "highway_env": peer_rate,
        "ratio_vs_highway_env": toolkit_rate["decisions_per_s"] / peer_rate["decisions_per_s"],
        "fraction_of_libsumo_limit": toolkit_rate["decisions_per_s"] / bare["decisions_per_s"],
        "machine": f"{platform.node()} {platform.machine()} {platform.python_version()}",
        "seconds_per_contender": args.seconds,
    }
    print(f"toolkit/Highway-v0 : {toolkit_rate['decisions_per_s']:8.0f} decisions/s  "
          f"{toolkit_rate['resets_per_s']:6.0f} resets/s")
    print(f"bare libsumo       : {bare['decisions_per_s']:8.0f} decisions/s  "
          f"({bare['us_per_sim_step']:.0f} µs per simulation step with reads)")
    print(f"highway-env        : {peer_rate['decisions_per_s']:8.0f} decisions/s  "
          f"{peer_rate['resets_per_s']:6.0f} resets/s")
    print(f"ratio toolkit / highway-env      : {result['ratio_vs_highway_env']:.1f}x")
    print(f"toolkit / bare libsumo (limit)   : {result['fraction_of_libsumo_limit']:.0%}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
