"""Decisions/s of the RAFT parking scene (§5.2) seen by the victim, against the single-agent parking env, in one run.

Both with the committed victim's policy in the loop; the scene also runs the frozen adversary (a fresh PPO
policy of A's spaces: untrained weights cost what trained ones do) through ``FrozenOthersEnv``. The same victim
env settings and episode seeds; resets count. The issue's target: the scene at >= 50% of the single-agent rate.
The two alternate in ``--rounds`` blocks, so a change of the machine's load hits both; the ratio is the median
of the rounds' ratios, and pooled (every decision over all the time, per env: each round drives other episodes,
so the rounds' ratios spread widely). ``--adversary`` drives a trained A instead: how close A comes decides how
often V's assist checks its fallbacks, the scene's largest cost beyond the lot's.

    python benchmarks/bench_adversarial_parking.py [--decisions 3000] [--rounds 5]
    python benchmarks/bench_adversarial_parking.py --training [--rounds 2]   # phase 2's PPO in each env

``--training`` times what phase 2 runs instead: PPO fine-tuning the victim (its RAFT settings: 8 in-process envs,
rollouts of 8192 steps), 16,384 steps per round and env; rollout steps/s (env steps + batched policy inference)
and total steps/s (with the updates, which cost the same in both).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import gymnasium as gym
from stable_baselines3 import PPO

import parking
from parking.adversarial import ADVERSARY, VICTIM, VICTIM_RECIPE
from toolkit.experiments.adversarial_parking import COMMITTED_VICTIM
from toolkit.training.inference import greedy_action
from toolkit.training.trainer import load_model


class Drive:
    """The victim's greedy decisions in one env, episode after episode (seeds 0, 1, ...), in timed blocks."""

    def __init__(self, env: gym.Env, victim: PPO) -> None:
        self.env, self.victim, self.seed, self.obs = env, victim, 0, None

    def rate(self, decisions: int) -> float:
        t0 = time.perf_counter()
        for _ in range(decisions):
            if self.obs is None:
                self.obs, _ = self.env.reset(seed=self.seed)
                self.seed += 1
            self.obs, _, terminated, truncated, _ = self.env.step(greedy_action(self.victim, self.obs))
            if terminated or truncated:
                self.obs = None
        return decisions / (time.perf_counter() - t0)


def training_rates(env_id: str, kwargs: dict, tmp: Path, name: str) -> tuple[float, float]:
    """Rollout and total steps/s of 16,384 steps of the victim's phase-2 PPO, from the committed victim."""
    from toolkit.experiments.adversarial_parking import VICTIM_PPO
    from toolkit.training import train

    result = train(env_id, kwargs, tmp / name, 16_384, n_envs=8, ppo=VICTIM_PPO, from_model=COMMITTED_VICTIM,
                   in_process=True, progress_bar=False, checkpoint_every=10**9)
    return result.timesteps / result.rollout_time_s, result.timesteps / result.wall_time_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--decisions", type=int, default=3000, help="decisions per env, over all rounds")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--training", action="store_true", help="time phase 2's PPO training in each env instead")
    parser.add_argument("--adversary", type=Path, default=None,
                        help="a trained adversary's model.zip instead of fresh weights (what A does changes how "
                             "often V's assist checks its fallbacks)")
    args = parser.parse_args()
    victim = load_model(COMMITTED_VICTIM)
    single = gym.make(parking.ENV_IDS["perpendicular"], overrides=VICTIM_RECIPE, observation_mode="ego_frame")
    with tempfile.TemporaryDirectory() as tmp:
        adversary = args.adversary or Path(tmp) / "adversary.zip"
        if args.adversary is None:  # fresh weights of A's spaces
            probe = gym.make(parking.ADVERSARIAL_ENV_ID, learner=ADVERSARY, frozen={VICTIM: str(COMMITTED_VICTIM)})
            PPO("MlpPolicy", probe, seed=0, device="cpu").save(adversary)
            probe.close()
        scene = gym.make(parking.ADVERSARIAL_ENV_ID, learner=VICTIM, frozen={ADVERSARY: str(adversary)})
        if args.training:
            single_id, single_kwargs = parking.ENV_IDS["perpendicular"], {"overrides": VICTIM_RECIPE,
                                                                            "observation_mode": "ego_frame"}
            scene_kwargs = {"learner": VICTIM, "frozen": {ADVERSARY: str(adversary)}}
            runs = [(training_rates(single_id, single_kwargs, Path(tmp), f"single{r}"),
                     training_rates(parking.ADVERSARIAL_ENV_ID, scene_kwargs, Path(tmp), f"scene{r}"))
                    for r in range(args.rounds)]
            for i, what in enumerate(("rollout", "total")):
                a, b = [statistics.median(x[k][i] for x in runs) for k in (0, 1)]
                ratios = [x[1][i] / x[0][i] for x in runs]
                print(f"{what:7s} steps/s: single-agent {a:6.0f}, RAFT scene {b:6.0f}: "
                      f"{100 * statistics.median(ratios):.0f}% (rounds {100 * min(ratios):.0f}-"
                      f"{100 * max(ratios):.0f}%)")
            return
        one, two = Drive(single, victim), Drive(scene, victim)
        block = args.decisions // args.rounds
        rates = [(one.rate(block), two.rate(block)) for _ in range(args.rounds)]
    ones, twos = zip(*rates, strict=True)
    ratios = [b / a for a, b in rates]
    print(f"single-agent parking + victim policy     : {statistics.median(ones):7.0f} decisions/s (median)")
    print(f"RAFT scene + victim + frozen adversary   : {statistics.median(twos):7.0f} decisions/s (median)")
    pooled = sum(1 / a for a in ones) / sum(1 / b for b in twos)  # all decisions over all time, per env
    print(f"ratio scene / single-agent               : {100 * statistics.median(ratios):.0f}% "
          f"(rounds {100 * min(ratios):.0f}-{100 * max(ratios):.0f}%; pooled {100 * pooled:.0f}%; target >= 50%)")


if __name__ == "__main__":
    main()
