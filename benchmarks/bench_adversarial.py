"""Joint decisions/s of the two-agent adversarial highway (§5.1) against the single-agent highway, in one run.

Both with their policies in the loop, as in training and evaluation: the single-agent env with a committed
victim model; the two-agent scene with the same victim model and a fresh PPO MlpPolicy of the adversary's
spaces (untrained weights cost what trained ones do). Same traffic settings (the scene's base config: 10–15
NPVs) and the same episode seeds; resets count (a decision's share of them). The issue's target: the scene at
≥ 50% of the single-agent rate.

    python benchmarks/bench_adversarial.py [--decisions 3000] [--victim MODEL] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from stable_baselines3.common.policies import ActorCriticPolicy

from toolkit.highway.adversarial import VICTIM, AdversarialHighwayConfig, AdversarialHighwayEnv
from toolkit.highway.env import HighwayEnv
from toolkit.training.trainer import load_model

DEFAULT_VICTIM = Path("results/highway/rightmost_assist/standard-maneuver/seed0/model.zip")


def timed(run_episode: Callable[[int], tuple[int, float]], decisions: int) -> dict[str, float]:
    """Episodes with seeds 0, 1, … until ``decisions`` decisions; wall time includes resets and inference.

    ``run_episode(seed)`` returns its decisions and the seconds its reset took.
    """
    done = episodes = 0
    resets = 0.0
    t0 = time.perf_counter()
    while done < decisions:
        n, reset_s = run_episode(episodes)
        done, resets, episodes = done + n, resets + reset_s, episodes + 1
    wall = time.perf_counter() - t0
    return {"decisions_per_s": done / wall, "decisions_per_s_without_resets": done / (wall - resets),
            "decisions": done, "episodes": episodes, "wall_s": wall, "reset_s": resets}


def single_agent(config: AdversarialHighwayConfig, victim: Any, decisions: int) -> dict[str, float]:
    env = HighwayEnv(config=config.base)
    try:
        def episode(seed: int) -> tuple[int, float]:
            t0 = time.perf_counter()
            obs, _ = env.reset(seed=seed)
            reset_s = time.perf_counter() - t0
            n, done = 0, False
            while not done:
                action, _ = victim.predict(obs, deterministic=True)
                obs, _, terminated, truncated, _ = env.step(action)
                n, done = n + 1, terminated or truncated
            return n, reset_s

        return timed(episode, decisions)
    finally:
        env.close()


def two_agent(config: AdversarialHighwayConfig, victim: Any, decisions: int) -> dict[str, float]:
    scene = AdversarialHighwayEnv(config)
    try:
        adversaries = {
            a: ActorCriticPolicy(scene.observation_space(a), scene.action_space(a), lambda _: 3e-4,
                                 net_arch=[64, 64])  # §5.1: a 2-layer MLP of 64 units, as SB3's MlpPolicy here
            for a in scene.adversaries
        }
        for policy in adversaries.values():
            policy.set_training_mode(False)

        def episode(seed: int) -> tuple[int, float]:
            t0 = time.perf_counter()
            obs, _ = scene.reset(seed=seed)
            reset_s = time.perf_counter() - t0
            n = 0
            while scene.agents:
                actions = {VICTIM: victim.predict(obs[VICTIM], deterministic=True)[0]}
                for a, policy in adversaries.items():
                    actions[a] = policy.predict(obs[a], deterministic=True)[0]
                obs, *_ = scene.step(actions)
                n += 1
            return n, reset_s

        return timed(episode, decisions)
    finally:
        scene.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--decisions", type=int, default=3000, help="decisions per contender")
    parser.add_argument("--victim", type=Path, default=DEFAULT_VICTIM, help="the victim's SB3 model")
    parser.add_argument("--end-on-overtake", action="store_true",
                        help="end scene episodes when V passes A (phase 1's setting; shorter episodes)")
    parser.add_argument("--json", type=Path, help="also write the numbers here")
    args = parser.parse_args()

    torch.set_num_threads(1)  # as toolkit.training.train: small MLPs, few cores
    torch.distributions.Distribution.set_default_validate_args(False)
    victim = load_model(args.victim)
    config = AdversarialHighwayConfig(end_on_overtake=args.end_on_overtake)
    single = single_agent(config, victim, args.decisions)
    joint = two_agent(config, victim, args.decisions)
    result = {
        "single_agent": single,
        "two_agent": joint,
        "ratio": joint["decisions_per_s"] / single["decisions_per_s"],
        "ratio_without_resets": joint["decisions_per_s_without_resets"] / single["decisions_per_s_without_resets"],
        "victim_model": str(args.victim),
        "end_on_overtake": args.end_on_overtake,
        "machine": f"{platform.node()} {platform.machine()} {platform.python_version()}",
    }
    print(f"single-agent highway + victim policy   : {single['decisions_per_s']:7.0f} decisions/s "
          f"({single['decisions']} in {single['episodes']} episodes)")
    print(f"two-agent scene + victim + adversary   : {joint['decisions_per_s']:7.0f} joint decisions/s "
          f"({joint['decisions']} in {joint['episodes']} episodes)")
    print(f"ratio two-agent / single-agent         : {result['ratio']:.0%} (target >= 50%); "
          f"{result['ratio_without_resets']:.0%} without resets (the untrained adversary's episodes are short)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
