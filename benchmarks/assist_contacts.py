"""How often a car driven at random still touches something under each brake-assist mode (parking env).

Full throttle, a new uniform random steering / brake / gear command every three decisions, in perpendicular
lots of 15-20 parked cars (phase 3: a contact ends the episode): the harshest driving the assist has to catch.
Counts the episodes that ended in a contact, with no assist, with the braking assist (``assist.enabled``) and
with its steering fallback (``assist.steer_fallback``).

    python benchmarks/assist_contacts.py --episodes 200 --json results/benchmarks/assist_contacts.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import parking  # noqa: F401  (registers the ids)
from toolkit.runinfo import git_commit, machine, utc_now

DENSE = {"phases.3.npv_range": [15, 20]}
MODES = {
    "none": DENSE,
    "braking": {**DENSE, "assist.enabled": True},
    "steer_fallback": {**DENSE, "assist.enabled": True, "assist.steer_fallback": True},
}


def random_drives(overrides: dict[str, Any], episodes: int, seed: int = 0) -> dict[str, int]:
    """Episodes ``0..episodes-1`` (reset seeds) driven at random; contacts and assisted decisions counted."""
    env = gym.make("parking/Perpendicular-v0", overrides=overrides)
    rng = np.random.default_rng(seed)
    out = {"episodes": episodes, "episodes_with_contact": 0, "decisions": 0, "braked": 0, "steered": 0}
    action = np.zeros(4, dtype=np.float32)
    for episode in range(episodes):
        env.reset(seed=episode)
        for t in range(240):
            if t % 3 == 0:
                action = rng.uniform(-1.0, 1.0, 4).astype(np.float32)
                action[0] = 1.0
            _, _, terminated, truncated, info = env.step(action)
            out["decisions"] += 1
            out["braked"] += bool(info["assist_brake"])
            out["steered"] += bool(info["assist_steer"])
            if info["step_collision"]:
                out["episodes_with_contact"] += 1
                break
            if terminated or truncated:
                break
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--json", type=Path, default=None, help="write the counts and the run's metadata here")
    args = parser.parse_args(argv)
    result = {mode: random_drives(overrides, args.episodes) for mode, overrides in MODES.items()}
    for mode, r in result.items():
        print(f"{mode:15s} contact in {r['episodes_with_contact']:4d} of {r['episodes']} episodes; "
              f"braked {r['braked']}, steered {r['steered']} of {r['decisions']} decisions")
    if args.json:
        meta = {"command": f"python benchmarks/assist_contacts.py --episodes {args.episodes} --json {args.json}",
                "git_commit": git_commit(), "machine": machine(), "finished_utc": utc_now()}
        args.json.write_text(json.dumps({"results": result, **meta}, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
