"""PPOConfig.log_std_max: the policy's spread is capped in every rollout and in the saved model."""

from __future__ import annotations

import math

import pytest
import torch

import parking  # noqa: F401  (registers the envs)
from toolkit.errors import ToolkitError
from toolkit.training.config import PPOConfig
from toolkit.training.trainer import load_model, train

# A large entropy bonus on a tiny net: without the cap, log σ rises from SB3's initial 0 within a few updates.
_WIDENING = {"rollout_steps": 64, "batch_size": 32, "n_epochs": 10, "ent_coef": 5.0, "learning_rate": 1e-2,
             "net_arch": (8,)}


def _train(tmp_path, log_std_max: float | None) -> torch.Tensor:
    result = train(
        "parking/Perpendicular-v0", {}, tmp_path, 256, n_envs=1, ppo=PPOConfig(**_WIDENING, log_std_max=log_std_max),
        checkpoint_every=128, progress_bar=False, in_process=True,
    )
    return load_model(result.model_path).policy.log_std.detach()


def test_an_entropy_bonus_widens_the_free_policy(tmp_path) -> None:
    assert bool((_train(tmp_path, None) > 0.1).all())


def test_the_cap_holds_in_the_saved_model_and_its_checkpoints(tmp_path) -> None:
    cap = -0.3
    assert torch.allclose(_train(tmp_path, cap), torch.full((4,), cap))  # the bonus pushes it onto the cap
    checkpoints = sorted((tmp_path / "checkpoints").glob("ppo_*_steps.zip"))
    assert len(checkpoints) >= 2
    for checkpoint in checkpoints:
        assert bool((load_model(checkpoint).policy.log_std <= cap + 1e-6).all()), checkpoint.name


@pytest.mark.parametrize("value", [math.inf, math.nan, "0"])
def test_a_cap_that_is_not_a_finite_number_is_refused(value) -> None:
    with pytest.raises(ToolkitError, match="log_std_max must be a finite number"):
        PPOConfig(log_std_max=value)
    with pytest.raises(ToolkitError, match="log_std_max must be a finite number"):
        PPOConfig().with_overrides({"log_std_max": value})
