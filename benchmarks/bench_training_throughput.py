"""Training throughput over the raw env rate of the same config (issue 45's target: >= 0.75).

For one env config, in one run: the raw rate (one env, one process, uniformly random actions) and PPO's
training rate through ``toolkit.training.train`` with the envs in the learner's process (``DummyVecEnv``, what
``toolkit parking`` used before) and in ``--workers`` worker processes (``toolkit.training.vec_env``), each
repeated ``--rounds`` times in turn, so the machine's drift falls on every mode alike. The ratio is taken only
between measurements of the same resolved env config (``throughput_ratio`` refuses others).

    python benchmarks/bench_training_throughput.py --layout perpendicular --observation ego_frame --net 64,64 \\
        --config perpendicular-route [--timesteps 65536] [--rounds 2] [--workers 2] [--json PATH]
    python benchmarks/bench_training_throughput.py --env highway [--n-envs 4]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from toolkit.runinfo import machine
from toolkit.training import PPOConfig, train
from toolkit.training.trainer import import_env_package


@dataclass(frozen=True)
class Measurement:
    """Env steps per second of one mode on one env config (``env`` is the resolved config, as a dict)."""

    mode: str
    env_id: str
    env: dict[str, Any]
    steps_per_s: float
    detail: dict[str, float]


def throughput_ratio(training: Measurement, raw: Measurement) -> float:
    """Training steps/s over the raw env's, refusing two different env configs (a ratio across configs says
    nothing: a denser lot alone halves the raw rate)."""
    if (training.env_id, training.env) != (raw.env_id, raw.env):
        raise ValueError(f"the ratio needs one env config: {training.mode} ran {training.env_id} {training.env}, "
                         f"{raw.mode} ran {raw.env_id} {raw.env}")
    return training.steps_per_s / raw.steps_per_s


def raw_rate(env_id: str, env_kwargs: dict[str, Any], steps: int, seed: int = 0) -> Measurement:
    """One env in this process, random actions, resets included."""
    import_env_package(env_id)
    env = gym.make(env_id, **env_kwargs)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    wall = time.perf_counter() - t0
    env.close()
    return Measurement("raw env", env_id, _plain(env_kwargs), steps / wall, {"wall_s": wall})


def training_rate(mode: str, env_id: str, env_kwargs: dict[str, Any], timesteps: int, ppo: PPOConfig,
                  n_envs: int, **vec: Any) -> Measurement:
    """A fresh PPO agent trained ``timesteps`` steps, no checkpoints: steps/s and the rollout/update split."""
    with tempfile.TemporaryDirectory() as tmp:
        r = train(env_id, env_kwargs, Path(tmp), timesteps, n_envs=n_envs, ppo=ppo, progress_bar=False,
                  checkpoint_every=10**12, **vec)
    return Measurement(mode, env_id, _plain(env_kwargs), r.timesteps / r.wall_time_s,
                       {"wall_s": r.wall_time_s, "rollout_s": r.rollout_time_s, "update_s": r.update_time_s})


def _plain(value: Any) -> Any:
    """A config as JSON-comparable plain data."""
    return json.loads(json.dumps(value, default=lambda o: o.to_dict() if hasattr(o, "to_dict") else str(o)))


def parking_setup(args: argparse.Namespace) -> tuple[str, dict[str, Any], PPOConfig]:
    from toolkit.experiments.parking import THESIS_PPO, ParkingRun
    from toolkit.presets import resolve_command

    resolved = resolve_command("parking", args.config, args.ppo, None, None)
    ppo = replace(THESIS_PPO, net_arch=tuple(int(w) for w in args.net.split(",")))
    ppo = ppo.with_overrides(resolved.ppo) if resolved.ppo else ppo
    run = ParkingRun(layout=args.layout, observation_mode=args.observation, env_overrides=resolved.env, ppo=ppo,
                     n_envs=args.n_envs, curriculum=args.phase is not None, level=args.level)
    return run.env_id, run.env_kwargs(phase=args.phase or len(run.env_config().phases)), ppo


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", choices=["parking", "highway"], default="parking")
    parser.add_argument("--layout", default="perpendicular")
    parser.add_argument("--level", type=int)
    parser.add_argument("--observation", default="ego_frame")
    parser.add_argument("--net", default="64,64")
    parser.add_argument("--config", nargs="+", default=["perpendicular-route"])
    parser.add_argument("--ppo", nargs="+")
    parser.add_argument("--phase", type=int, default=1, help="curriculum phase (parking; default 1)")
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--workers", type=int, nargs="+", default=[2],
                        help="worker-process counts to try (0: none; libsumo holds one simulation per process, so the "
                        "highway's envs take one process each: --env highway --workers 0)")
    parser.add_argument("--timesteps", type=int, default=65_536)
    parser.add_argument("--raw-steps", type=int, default=20_000)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    if args.env == "parking":
        env_id, env_kwargs, ppo = parking_setup(args)
        modes = {"in process": {"in_process": True},
                 **{f"{w} workers": {"env_workers": w} for w in args.workers if w}}
    else:
        from toolkit.highway import ENV_ID

        env_id, env_kwargs, ppo = ENV_ID, {}, PPOConfig()
        modes = {f"{args.n_envs} subprocesses": {}}
    runs: dict[str, list[Measurement]] = {"raw env": [], **{m: [] for m in modes}}
    for _ in range(args.rounds):
        runs["raw env"].append(raw_rate(env_id, env_kwargs, args.raw_steps))
        for mode, vec in modes.items():
            runs[mode].append(training_rate(mode, env_id, env_kwargs, args.timesteps, ppo, args.n_envs, **vec))
    raw = runs["raw env"]
    result: dict[str, Any] = {"env_id": env_id, "env": raw[0].env, "ppo": ppo.to_dict(), "n_envs": args.n_envs,
                              "timesteps": args.timesteps, "rounds": args.rounds, "machine": machine(), "modes": {}}
    print(f"{env_id}, {args.n_envs} envs, {args.timesteps} steps per training, {args.rounds} rounds")
    for mode, ms in runs.items():
        ratios = [throughput_ratio(m, r) for m, r in zip(ms, raw, strict=True)]
        detail = {k: float(np.mean([m.detail[k] for m in ms])) for k in ms[0].detail}
        result["modes"][mode] = {"steps_per_s": [round(m.steps_per_s, 1) for m in ms],
                                 "ratio_to_raw": [round(x, 3) for x in ratios], **detail}
        print(f"  {mode:>14}: {statistics.median(m.steps_per_s for m in ms):8.0f} steps/s, "
              f"ratio to raw {statistics.median(ratios):.2f}  "
              + " ".join(f"{k} {v:.1f}" for k, v in detail.items()))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
