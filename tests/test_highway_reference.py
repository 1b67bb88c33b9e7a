"""HighwayEnv's seeded trajectories are pinned: refactors of the shared highway pieces (executor, observation)
for the adversarial scene must leave the single-agent env bit-identical.

The digests were recorded with the code before the refactor (commit 55511e24) on SUMO 1.28 / numpy 2.4; a
SUMO or numpy upgrade that changes floating-point results needs them re-recorded deliberately.
"""

import hashlib

import numpy as np
import pytest

from toolkit.highway.env import HighwayEnv

# (config overrides, seed) -> sha256 of the episode's observations (float32) and rewards (float64)
REFERENCE = {
    ("maneuver", 7): "9a89c9bac625b802bb91980e6cb1e12fb28c42446dcf970f96fb21c2ff400682",
    ("low-level", 8): "10ecb1a309c9bbd0dc90204a13d21580d9bfbc4d556e114e2d62be3beec50af9",
    ("low-level", 10): "a1a3f7b9d9c67388e796d27eed6e0185ee071d205f1ece0e67edd31a775b5825",
    ("rightmost_assist", 9): "5611adb472107001ba71de506ed7c88a93035bcd919dbc2d373abc340daf73ce",
}
CONFIGS = {
    "maneuver": {},
    "low-level": {"actions": "low-level"},
    "rightmost_assist": {"ego": {"lane_change_assist": "rightmost"}},  # the rightmost-assist preset
}


def trajectory_digest(config: dict, seed: int) -> str:
    env = HighwayEnv(config=config)
    try:
        actions = np.random.default_rng(seed).integers(env.action_space.n, size=60)
        obs, _ = env.reset(seed=seed)
        observations, rewards = [obs], []
        for a in actions:
            obs, reward, terminated, truncated, _ = env.step(int(a))
            observations.append(obs)
            rewards.append(reward)
            if terminated or truncated:
                break
    finally:
        env.close()
    digest = hashlib.sha256(np.stack(observations).astype(np.float32).tobytes())
    digest.update(np.asarray(rewards, dtype=np.float64).tobytes())
    return digest.hexdigest()


@pytest.mark.parametrize("name, seed", list(REFERENCE))
def test_seeded_highway_trajectory_is_unchanged(name, seed):
    assert trajectory_digest(CONFIGS[name], seed) == REFERENCE[(name, seed)]
