"""Fine-tuning onto appended observation inputs: the widened model starts as the original, a misfit is refused."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

import parking  # noqa: F401  (registers the envs)
from toolkit.cli import main
from toolkit.errors import ToolkitError
from toolkit.training.trainer import load_model
from toolkit.training.widen import load_widened

ASSIST = {"assist.enabled": True}
HOLD = {**ASSIST, "obs.assist_hold": True}


def _venv(overrides: dict) -> DummyVecEnv:
    return DummyVecEnv([lambda: gym.make("parking/Perpendicular-v0", overrides=overrides)])


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A small PPO after one update (so its Adam moments exist), saved."""
    path = tmp_path_factory.mktemp("widen") / "model.zip"
    model = PPO("MlpPolicy", _venv(ASSIST), n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": [16, 16]})
    model.learn(64)
    model.save(path)
    return path


def test_a_widened_model_acts_and_values_as_the_original(trained) -> None:
    original = load_model(trained)
    venv = _venv(HOLD)
    widened = load_widened(original, trained, venv, 2, learning_rate=1e-4)
    assert widened.observation_space.shape == (342,) and original.observation_space.shape == (340,)
    obs = np.random.default_rng(0).uniform(-1, 1, (32, 342)).astype(np.float32)
    with torch.no_grad():
        a_old, _ = original.predict(obs[:, :340], deterministic=True)
        a_new, _ = widened.predict(obs, deterministic=True)
        v_old = original.policy.predict_values(torch.as_tensor(obs[:, :340]))
        v_new = widened.policy.predict_values(torch.as_tensor(obs))
    assert np.allclose(a_old, a_new, atol=1e-5) and torch.allclose(v_old, v_new, atol=1e-5)
    first = widened.policy.mlp_extractor.policy_net[0].weight
    assert first.shape == (16, 342) and not first[:, 340:].any() and first[:, :340].abs().sum() > 0
    moments = widened.policy.optimizer.state_dict()["state"]
    old_moments = original.policy.optimizer.state_dict()["state"]
    assert len(moments) == len(old_moments) > 0
    i = next(i for i, m in moments.items() if m["exp_avg"].shape == (16, 342))
    assert not moments[i]["exp_avg"][:, 340:].any()
    assert torch.equal(moments[i]["exp_avg"][:, :340], old_moments[i]["exp_avg"])
    assert widened.learning_rate == 1e-4


def test_a_model_that_is_not_a_prefix_of_the_observation_is_refused(trained) -> None:
    original = load_model(trained)
    with pytest.raises(ToolkitError, match="it reads 340 observation values, the env gives 342"):
        load_widened(original, trained, _venv(HOLD), 3)


def test_the_cli_fine_tunes_a_model_onto_the_assist_hold_observation(trained, tmp_path, capsys) -> None:
    config = tmp_path / "hold.json"
    config.write_text(json.dumps(HOLD))
    ppo = tmp_path / "ppo.json"
    ppo.write_text('{"rollout_steps": 256, "batch_size": 64, "n_epochs": 1}')

    def tune(start, out, *extra):
        return main(["parking", "--from-model", str(start), "--config", str(config), "--ppo", str(ppo),
                     "--timesteps", "256", "--n-envs", "2", "--eval-episodes", "1", "--out", str(tmp_path / out),
                     "--no-progress", *extra])

    assert tune(trained, "tuned") == 0
    tuned = tmp_path / "tuned" / "seed0" / "model.zip"
    assert load_model(tuned).observation_space.shape == (342,)
    assert tune(tuned, "again") == 0  # a model that already reads the hold loads as it is
    assert tune(trained, "other", "--observation", "ego_frame") == 2  # another observation is refused
    err = capsys.readouterr().err  # refused before any work, by the check of every --from-model against the env
    assert "does not fit this environment" in err and "(340,)" in err and "(352,)" in err
