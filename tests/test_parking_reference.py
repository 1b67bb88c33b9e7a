"""ParkingEnv's seeded trajectories are pinned: the adversarial parking scene (parking.adversarial) composes the
single-agent env and its edits for it (the ``target_reversed`` reset option) must leave it bit-identical.

The digests were recorded with the code before those edits (commit c89e365c) on pymunk 7.4 / numpy 2.4 / torch
2.13; an upgrade that changes floating-point results needs them re-recorded deliberately.
"""

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from parking.env import ParkingEnv
from toolkit.training.trainer import load_model

# The committed perpendicular agent of Table 4.13 and its evaluation settings (its -eval run's recorded ones)
RESULTS = Path("results/parking/table_4_13")
COMMITTED_VICTIM = RESULTS / "headline-seed2/seed2/model.zip"
VICTIM_SETTINGS = {**json.loads((RESULTS / "headline-seed2-eval/run.json").read_text())["env_overrides"],
                   "obs.mode": "ego_frame"}

# (config, seed) -> sha256 of an episode of uniform random actions: observations (float32), rewards and reward
# components (float64), and the final info
RANDOM_ACTIONS = {
    ("thesis", 3): "16adb33d25faf8239b0d80a54c8bdd096a447ee2a45485c5cfa68c2b7c75128a",
    ("victim", 5): "609bdb05e067a3b68403b7fffd5d2c4def8ce56061b999dd0aa9486cb88db737",
    ("victim", 11): "3c61a3baee2f8d611e92fa58f4573ed6dfd8621ca7dad7257c392aeefcc650c2",
    ("phase1", 2): "91b92ab1259561ac7e4f226ed589baf2ad4d9703d59237db379d0a250533f2f3",
}
# evaluation seed -> (decisions, sha256) of the committed victim's greedy episode in its own settings
COMMITTED_VICTIM_EPISODES = {
    1000000: (66, "9e2435d2083234e7fda5547f60e05570cb7906e5fab6bff66f7356055d1ce653"),
    1000002: (93, "00341323f98e4596554bd3bdda803d3b1cab03af2d6f06cc1c97ad1c2d4ec3c4"),
}
CONFIGS = {"thesis": {}, "victim": VICTIM_SETTINGS, "phase1": {"phase": 1}}


def _final(digest, info):
    digest.update(repr(sorted((k, v) for k, v in info.items() if k != "reward_components")).encode())
    return digest.hexdigest()


@pytest.mark.parametrize("name, seed", sorted(RANDOM_ACTIONS))
def test_seeded_random_action_episodes_are_unchanged(name, seed):
    env = ParkingEnv("perpendicular", overrides=CONFIGS[name])
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    digest = hashlib.sha256(obs.astype(np.float32).tobytes())
    for _ in range(240):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        digest.update(obs.astype(np.float32).tobytes())
        digest.update(np.float64(reward).tobytes())
        components = info["reward_components"]
        digest.update(np.asarray([components[k] for k in sorted(components)], dtype=np.float64).tobytes())
        if terminated or truncated:
            break
    assert _final(digest, info) == RANDOM_ACTIONS[(name, seed)]


def test_the_committed_victims_episodes_are_unchanged():
    model = load_model(COMMITTED_VICTIM)
    env = ParkingEnv("perpendicular", overrides=VICTIM_SETTINGS)
    for seed, (length, expected) in COMMITTED_VICTIM_EPISODES.items():
        obs, _ = env.reset(seed=seed)
        digest = hashlib.sha256(obs.astype(np.float32).tobytes())
        steps = 0
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            steps += 1
            digest.update(obs.astype(np.float32).tobytes())
            digest.update(np.float64(reward).tobytes())
            if terminated or truncated:
                break
        assert (steps, info["termination_reason"]) == (length, "success")
        assert _final(digest, info) == expected
