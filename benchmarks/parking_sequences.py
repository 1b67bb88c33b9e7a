"""Record, or compare against a recording, the full step sequences of seeded parking episodes (issue 34).

A refactor of ``parking.env`` must leave every episode bit-identical: this replays ~30 seeded episodes per
case (each layout with uniform random actions in the thesis settings, with the brake assist and the optional
observation/reward terms on, and with the committed perpendicular agent in its own settings ``VICTIM_RECIPE``),
plus a few episodes of the two-car adversarial scene, and keeps every (obs, reward, terminated, truncated,
info). ``compare`` checks them with ``np.array_equal`` on observations and ``==`` on rewards and infos.

    python benchmarks/parking_sequences.py record runs/parking_sequences.pkl   # before the change
    python benchmarks/parking_sequences.py compare runs/parking_sequences.pkl  # after it
"""

from __future__ import annotations

import argparse
import gzip
import pickle
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from parking.adversarial import VICTIM, VICTIM_RECIPE, AdversarialParkingEnv
from parking.env import ParkingEnv

COMMITTED_VICTIM = Path("results/parking/table_4_13/headline-seed2/seed2/model.zip")
LAYOUTS = ("perpendicular", "skewed", "parallel")
# Random-action settings: the thesis defaults; the assist with its fallback, penalty and hold inputs; every
# optional observation and reward term (phase 1: non-terminal collisions, so episodes run long).
RANDOM_CASES: dict[str, dict[str, Any]] = {
    "thesis": {},
    "assist": {"assist.enabled": True, "assist.steer_fallback": True, "assist.brake_penalty": 0.1,
               "obs.assist_hold": True, "obs.mode": "ego_frame"},
    "assist_brake_only": {"assist.enabled": True, "assist.brake_penalty": 0.05},
    "extras": {"phase": 1, "obs.mode": "ego_frame", "obs.lot_pose": True, "obs.near_target_m": 2.0,
               "obs.path_ahead": True, "reward.guidance": "free_space_path", "reward.clearance_weight": 0.1,
               "reward.charge_dense_after_failure": True, "reward.heading_symmetric": True},
    "thesis_extras": {"obs.lot_pose": True, "obs.near_target_m": 1.0, "obs.path_ahead": True,
                      "reward.charge_dense_after_failure": True, "vehicle.max_speed_mps": 2.78},
}
# Parallel, driving forward with a little random steering: the far-side exit and the forward-pass reward,
# which random actions never reach.
FORWARD_CASE: dict[str, Any] = {"phase": 1, "reward.charge_dense_after_failure": True}
EPISODES = 30
MODEL_EPISODES = 30
SCENE_EPISODES = 6
SEED0 = 1_000_000


def _episode(env: Any, seed: int, act: Callable[[np.ndarray], np.ndarray]) -> list[Any]:
    """[reset (obs, info), then each step's (obs, reward, terminated, truncated, info)] of one seeded episode."""
    obs, info = env.reset(seed=seed)
    out: list[Any] = [(obs.copy(), info)]
    while True:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        out.append((obs.copy(), reward, terminated, truncated, info))
        if terminated or truncated:
            return out


def _random_policy(seed: int) -> Callable[[np.ndarray], np.ndarray]:
    rng = np.random.default_rng(seed)
    return lambda _obs: rng.uniform(-1.0, 1.0, 4).astype(np.float32)


def _forward_policy(seed: int) -> Callable[[np.ndarray], np.ndarray]:
    rng = np.random.default_rng(seed)
    return lambda _obs: np.array([0.4, rng.uniform(-0.15, 0.15), 0.0, -1.0], dtype=np.float32)


def episodes() -> Iterator[tuple[str, list[Any]]]:
    """(case name, episode) for every case, in a fixed order."""
    for layout in LAYOUTS:
        for case, overrides in RANDOM_CASES.items():
            env = ParkingEnv(layout, overrides=overrides)
            for k in range(EPISODES):
                yield f"{layout}/{case}/{k}", _episode(env, SEED0 + k, _random_policy(k))
    env = ParkingEnv("parallel", overrides=FORWARD_CASE)
    for k in range(EPISODES):
        yield f"parallel/forward/{k}", _episode(env, SEED0 + k, _forward_policy(k))
    from toolkit.training.trainer import load_model

    model = load_model(COMMITTED_VICTIM)
    for layout in LAYOUTS:
        env = ParkingEnv(layout, overrides=VICTIM_RECIPE)
        for k in range(MODEL_EPISODES):
            yield f"{layout}/committed/{k}", _episode(env, SEED0 + k,
                                                      lambda obs: model.predict(obs, deterministic=True)[0])
    scene = AdversarialParkingEnv()
    for k in range(SCENE_EPISODES):
        rng = np.random.default_rng(k)
        obs, infos = scene.reset(seed=SEED0 + k)
        out: list[Any] = [(obs[VICTIM].copy(), infos[VICTIM])]
        while scene.agents:
            actions = {a: rng.uniform(-1.0, 1.0, 4).astype(np.float32) for a in scene.agents}
            obs, rewards, terms, truncs, infos = scene.step(actions)
            out.append((obs[VICTIM].copy(), rewards[VICTIM], terms[VICTIM], truncs[VICTIM], infos[VICTIM]))
        yield f"scene/{k}", out


def _same(a: Any, b: Any) -> bool:
    """Equal observations (array_equal), rewards, flags and infos (==), element by element."""
    if len(a) != len(b):
        return False
    return all(np.array_equal(x[0], y[0]) and x[0].dtype == y[0].dtype and x[1:] == y[1:]
               for x, y in zip(a, b, strict=True))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("record", "compare"))
    ap.add_argument("path", type=Path)
    args = ap.parse_args(argv)
    if args.mode == "record":
        data = dict(episodes())
        args.path.parent.mkdir(parents=True, exist_ok=True)  # runs/ in a fresh clone
        with gzip.open(args.path, "wb") as f:
            pickle.dump(data, f)
        steps = sum(len(e) - 1 for e in data.values())
        reasons: dict[str, int] = {}
        for e in data.values():
            r = e[-1][4].get("termination_reason")
            reasons[r] = reasons.get(r, 0) + 1
        print(f"recorded {len(data)} episodes, {steps} steps -> {args.path}; termination reasons {reasons}")
        return 0
    with gzip.open(args.path, "rb") as f:
        ref = pickle.load(f)
    bad, seen, steps = [], set(), 0
    for name, episode in episodes():
        seen.add(name)
        steps += len(episode) - 1
        if name not in ref or not _same(ref[name], episode):
            bad.append(name)
    missing = sorted(set(ref) - seen)
    print(f"compared {len(seen)} episodes, {steps} steps: {len(bad)} differ {bad[:10]}, {len(missing)} missing")
    return 1 if bad or missing else 0


if __name__ == "__main__":
    sys.exit(main())
