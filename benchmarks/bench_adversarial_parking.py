"""Decisions/s of the RAFT parking scene (§5.2) seen by the victim, against the single-agent parking env, in one run.

Both with the committed victim's policy in the loop; the scene also runs the frozen adversary (a fresh PPO
policy of A's spaces: untrained weights cost what trained ones do) through ``FrozenOthersEnv``. The same victim
env settings and episode seeds; resets count. The issue's target: the scene at >= 50% of the single-agent rate.

    python benchmarks/bench_adversarial_parking.py [--decisions 3000]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import gymnasium as gym
from stable_baselines3 import PPO

import parking
from parking.adversarial import ADVERSARY, VICTIM, VICTIM_RECIPE
from toolkit.experiments.adversarial_parking import COMMITTED_VICTIM
from toolkit.training.trainer import load_model


def rate(env: gym.Env, victim: PPO, decisions: int) -> float:
    done, seed = 0, 0
    t0 = time.perf_counter()
    while done < decisions:
        obs, _ = env.reset(seed=seed)
        seed += 1
        over = False
        while not over and done < decisions:
            obs, _, terminated, truncated, _ = env.step(victim.predict(obs, deterministic=True)[0])
            over, done = terminated or truncated, done + 1
    return done / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--decisions", type=int, default=3000)
    args = parser.parse_args()
    victim = load_model(COMMITTED_VICTIM)
    single = gym.make(parking.ENV_IDS["perpendicular"], overrides=VICTIM_RECIPE, observation_mode="ego_frame")
    with tempfile.TemporaryDirectory() as tmp:
        probe = gym.make(parking.ADVERSARIAL_ENV_ID, learner=ADVERSARY, frozen={VICTIM: str(COMMITTED_VICTIM)})
        adversary = Path(tmp) / "adversary.zip"
        PPO("MlpPolicy", probe, seed=0, device="cpu").save(adversary)
        probe.close()
        scene = gym.make(parking.ADVERSARIAL_ENV_ID, learner=VICTIM, frozen={ADVERSARY: str(adversary)})
        one, two = rate(single, victim, args.decisions), rate(scene, victim, args.decisions)
    print(f"single-agent parking + victim policy     : {one:7.0f} decisions/s")
    print(f"RAFT scene + victim + frozen adversary   : {two:7.0f} decisions/s")
    print(f"ratio scene / single-agent               : {100 * two / one:.0f}% (target >= 50%)")


if __name__ == "__main__":
    main()
