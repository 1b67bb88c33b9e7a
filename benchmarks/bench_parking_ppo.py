"""Short PPO runs on a parking env: rollout-vs-update timing per network size, and a learnability check.

Not the thesis reproduction (that goes through the toolkit CLI); this answers two questions cheaply:
how much of a PPO step is simulation vs gradient update for the thesis's 2x512 MLP, and does phase 1 learn.

    python benchmarks/bench_parking_ppo.py --timing --nets 512,512 64,64       # 2 PPO iterations per net
    python benchmarks/bench_parking_ppo.py --minutes 10 --net 512,512           # one time-boxed training run
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

import parking


class _Clock(BaseCallback):
    """Rollout vs update wall time, per-rollout episode stats, and a wall-clock stop."""

    def __init__(self, budget_s: float | None = None, csv_path: Path | None = None) -> None:
        super().__init__()
        self.budget_s = budget_s
        self.csv_path = csv_path
        self.rollout_s = 0.0
        self.update_s = 0.0
        self.rows: list[dict[str, Any]] = []
        self._t_start = self._t_roll = self._t_end = 0.0
        self._eps: list[dict[str, Any]] = []
        self._stopped = False

    def _on_training_start(self) -> None:
        self._t_start = time.perf_counter()
        self._t_end = self._t_start

    def _on_rollout_start(self) -> None:
        now = time.perf_counter()
        if self.rows or self.rollout_s:
            self.update_s += now - self._t_end
        self._t_roll = now

    def _on_rollout_end(self) -> None:
        self._t_end = time.perf_counter()
        self.rollout_s += self._t_end - self._t_roll
        eps = self._eps
        row = {
            "timesteps": self.num_timesteps,
            "wall_s": round(self._t_end - self._t_start, 2),
            "episodes": len(eps),
            "success_rate": float(np.mean([e["success"] for e in eps])) if eps else float("nan"),
            "mean_return": float(np.mean([e["r"] for e in eps])) if eps else float("nan"),
            "mean_final_distance_m": float(np.mean([e["final_distance_m"] for e in eps])) if eps else float("nan"),
            "mean_length": float(np.mean([e["episode_length"] for e in eps])) if eps else float("nan"),
        }
        self.rows.append(row)
        self._eps = []
        print(json.dumps(row), flush=True)
        if self.csv_path is not None:
            with self.csv_path.open("w", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=list(row))
                w.writeheader()
                w.writerows(self.rows)

    def _on_training_end(self) -> None:
        if not self._stopped:  # learn() ended after an update: count it
            self.update_s += time.perf_counter() - self._t_end

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
            if done and "termination_reason" in info:
                self._eps.append({"success": info["success"], "r": info["episode"]["r"],
                                  "final_distance_m": info["final_distance_m"],
                                  "episode_length": info["episode_length"]})
        if self.budget_s is not None and time.perf_counter() - self._t_start >= self.budget_s:
            self._stopped = True
        return not self._stopped


def _venv(layout: str, phase: int, obs_mode: str, n_envs: int, seed: int, vec: str = "subproc") -> VecMonitor:
    cls = SubprocVecEnv if vec == "subproc" else DummyVecEnv
    venv = cls([parking.env_fn(layout, phase=phase, observation_mode=obs_mode) for _ in range(n_envs)])
    venv.seed(seed)
    return VecMonitor(venv)


def _ppo(venv: VecMonitor, net: tuple[int, ...], n_steps: int, batch: int, epochs: int, seed: int) -> PPO:
    return PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=batch, n_epochs=epochs, seed=seed, device="cpu",
               policy_kwargs={"net_arch": list(net)}, verbose=0)


def timing(nets: list[tuple[int, ...]], args: argparse.Namespace) -> list[dict[str, Any]]:
    """Two PPO iterations per network: seconds per env step spent in rollouts and in updates."""
    out = []
    for net in nets:
        venv = _venv(args.layout, args.phase, args.obs, args.n_envs, args.seed, args.vec)
        model = _ppo(venv, net, args.n_steps, args.batch, args.epochs, args.seed)
        clock = _Clock()
        total = 2 * args.n_steps * args.n_envs
        model.learn(total_timesteps=total, callback=clock)
        venv.close()
        steps = model.num_timesteps
        res = {"net": "x".join(map(str, net)), "vec": args.vec, "n_envs": args.n_envs, "steps": steps,
               "rollout_us_per_step": 1e6 * clock.rollout_s / steps,
               "update_us_per_step": 1e6 * clock.update_s / steps,
               "steps_per_s": steps / (clock.rollout_s + clock.update_s)}
        print(json.dumps(res), flush=True)
        out.append(res)
    return out


def main(argv: list[str] | None = None) -> None:
    """CLI entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layout", default="perpendicular")
    ap.add_argument("--phase", type=int, default=1)
    ap.add_argument("--obs", default="thesis", choices=("thesis", "ego_frame"))
    ap.add_argument("--n-envs", type=int, default=2)
    ap.add_argument("--vec", default="subproc", choices=("subproc", "dummy"), help="VecEnv class")
    ap.add_argument("--n-steps", type=int, default=1024, help="rollout length per env")
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timing", action="store_true", help="only time 2 iterations per --nets entry")
    ap.add_argument("--nets", nargs="+", default=["512,512", "64,64"])
    ap.add_argument("--net", default="512,512")
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--out", type=Path, default=Path("runs/bench"))
    args = ap.parse_args(argv)
    torch.set_num_threads(max(1, torch.get_num_threads()))
    args.out.mkdir(parents=True, exist_ok=True)
    if args.timing:
        res = timing([tuple(int(v) for v in n.split(",")) for n in args.nets], args)
        meta = vars(args) | {"out": str(args.out)}
        path = args.out / f"ppo_timing_{args.vec}{args.n_envs}.json"
        path.write_text(json.dumps({"args": meta, "results": res}, indent=2))
        return
    net = tuple(int(v) for v in args.net.split(","))
    venv = _venv(args.layout, args.phase, args.obs, args.n_envs, args.seed, args.vec)
    model = _ppo(venv, net, args.n_steps, args.batch, args.epochs, args.seed)
    stem = f"sanity_{args.layout}_phase{args.phase}_{args.obs}_{'x'.join(map(str, net))}"
    clock = _Clock(budget_s=60.0 * args.minutes, csv_path=args.out / f"{stem}.csv")
    model.learn(total_timesteps=10**9, callback=clock)
    venv.close()
    summary = {"args": vars(args) | {"out": str(args.out)}, "timesteps": model.num_timesteps,
               "rollout_s": clock.rollout_s, "update_s": clock.update_s, "first": clock.rows[:3],
               "last": clock.rows[-3:]}
    (args.out / f"{stem}.json").write_text(json.dumps(summary, indent=2))
    model.save(args.out / f"{stem}_model.zip")
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
