"""SB3 PPO training throughput (thesis hyperparameters) on toolkit/Highway-v0 and on highway-env alike.

Trains each for ``--timesteps`` steps in one run and prints steps/s, the rollout/update split and the
extrapolated wall time for the thesis's 200k steps. highway-env runs in one process (its envs are
pure Python, so more processes only add IPC); ours in ``--n-envs`` libsumo subprocesses.

    python benchmarks/bench_training.py [--timesteps 16384] [--n-envs 4] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from toolkit.highway import ENV_ID
from toolkit.runinfo import machine
from toolkit.training import PPOConfig, train


def bench_toolkit(timesteps: int, n_envs: int) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        r = train(ENV_ID, {}, Path(tmp), timesteps, n_envs=n_envs, progress_bar=False)
    return {"steps_per_s": r.timesteps / r.wall_time_s, "rollout_s": r.rollout_time_s, "update_s": r.update_time_s,
            "wall_s": r.wall_time_s, "timesteps": r.timesteps}


def bench_highway_env(timesteps: int) -> dict[str, float]:
    from bench_highway import highway_env_alike

    torch.set_num_threads(1)
    venv = DummyVecEnv([highway_env_alike])
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", **PPOConfig().sb3_kwargs(1))
    t0 = time.perf_counter()
    model.learn(timesteps)
    wall = time.perf_counter() - t0
    venv.close()
    return {"steps_per_s": model.num_timesteps / wall, "wall_s": wall, "timesteps": model.num_timesteps}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--timesteps", type=int, default=16384)
    parser.add_argument("--highway-env-timesteps", type=int, default=4096, help="it is ~50x slower")
    parser.add_argument("--n-envs", type=int, default=4)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    ours = bench_toolkit(args.timesteps, args.n_envs)
    peer = bench_highway_env(args.highway_env_timesteps)
    result = {"toolkit": ours, "highway_env": peer, "ratio": ours["steps_per_s"] / peer["steps_per_s"],
              "n_envs": args.n_envs, "machine": machine()}
    for name, r in (("toolkit/Highway-v0", ours), ("highway-env", peer)):
        minutes = 200_000 / r["steps_per_s"] / 60
        print(f"{name:20s}: {r['steps_per_s']:7.0f} steps/s -> 200k steps in {minutes:5.1f} min")
    print(f"rollout {ours['rollout_s']:.1f} s, update {ours['update_s']:.1f} s ({args.n_envs} env processes)")
    print(f"ratio: {result['ratio']:.1f}x")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    gym.logger.min_level = 40
    main()
