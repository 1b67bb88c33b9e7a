"""Fine-tune a model on an observation that appends new inputs to the one it was trained on.

The new inputs enter the first layers with zero weights (and zero Adam moments), so the widened model acts
and values exactly as the original until training gives the new inputs a use: the fine-tune starts from
the trained policy instead of from scratch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv

from toolkit.errors import ToolkitError


def _input_size(space: spaces.Space, what: str, path: Path) -> int:
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise ToolkitError(f"model {path}: only a flat Box observation can be widened, {what} is {space}")
    return int(space.shape[0])


def _widen(old: torch.Tensor, new: torch.Tensor, n_old: int) -> torch.Tensor:
    """``old`` padded to ``new``'s shape with zero input columns (a layer reading the observation)."""
    if old.shape == new.shape:
        return old
    if old.dim() == 2 and old.shape[0] == new.shape[0] and old.shape[1] == n_old:
        out = torch.zeros_like(new)
        out[:, :n_old] = old
        return out
    raise ToolkitError(f"cannot widen a parameter of shape {tuple(old.shape)} to {tuple(new.shape)}")


def load_widened(model: PPO, path: Path, env: VecEnv, appended: int, **settings: Any) -> PPO:
    """A PPO on ``env`` whose observation is ``model``'s followed by ``appended`` new values.

    ``model`` is the loaded original (from ``path``, named in errors); ``settings`` are SB3 PPO arguments
    of the fine-tuning run. The network architecture stays the original's.
    """
    n_old = _input_size(model.observation_space, "the model's", path)
    n_new = _input_size(env.observation_space, "the env's", path)
    if n_new != n_old + appended:
        raise ToolkitError(f"model {path} does not fit this environment: it reads {n_old} observation values, "
                           f"the env gives {n_new} (its new inputs are the last {appended})")
    if model.action_space != env.action_space:
        raise ToolkitError(f"model {path} does not fit this environment: action space {model.action_space} "
                           f"!= {env.action_space}")
    widened = PPO("MlpPolicy", env, device="cpu", verbose=0, policy_kwargs=model.policy_kwargs, **settings)
    new_state = widened.policy.state_dict()
    widened.policy.load_state_dict(
        {k: _widen(v, new_state[k], n_old) for k, v in model.policy.state_dict().items()})
    old_opt, new_opt = model.policy.optimizer.state_dict(), widened.policy.optimizer.state_dict()
    params = list(widened.policy.parameters())
    for i, moments in old_opt["state"].items():
        new_opt["state"][i] = {k: _widen(v, torch.zeros_like(params[i]), n_old) if v.dim() else v.clone()
                               for k, v in moments.items()}
    widened.policy.optimizer.load_state_dict(new_opt)
    return widened
