"""A policy's most likely action without SB3 ``predict``'s per-call overhead.

``predict`` switches every module to eval mode (a recursive ``train(False)``) and builds a torch ``Normal`` on
every call; for a frozen adversary or an evaluated victim, stepped once per decision, that is about a third of
the policy's cost. For a PPO policy with a diagonal Gaussian over a ``Box``, the most likely action is the
actor's mean, clipped to the space as ``predict`` clips it: the same operations on the same tensors, so the
same action bit for bit (``tests/test_inference.py``). Any other policy goes through ``predict``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy


def has_fast_mean(model: Any) -> bool:
    """Whether ``greedy_action`` can take the actor's mean directly (else it calls ``predict``): a PPO Gaussian
    policy over a ``Box``, in eval mode (which ``predict`` would set; a module in training mode may differ)."""
    policy = getattr(model, "policy", None)
    return (isinstance(policy, ActorCriticPolicy) and not policy.training
            and isinstance(policy.action_dist, DiagGaussianDistribution)
            and isinstance(policy.action_space, spaces.Box) and not policy.squash_output
            and isinstance(policy.observation_space, spaces.Box))


def greedy_action(model: Any, obs: Any) -> np.ndarray:
    """``model.predict(obs, deterministic=True)[0]``, faster where it can be (``predict`` itself puts the policy
    in eval mode, so from the second call on a model that nothing trains takes the fast path)."""
    if not has_fast_mean(model):
        return model.predict(obs, deterministic=True)[0]
    policy = model.policy
    obs_tensor, vectorized = policy.obs_to_tensor(obs)
    with torch.no_grad():
        features = policy.extract_features(obs_tensor, policy.pi_features_extractor)
        mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
    actions = mean.cpu().numpy().reshape((-1, *policy.action_space.shape))
    actions = np.clip(actions, policy.action_space.low, policy.action_space.high)
    return actions if vectorized else actions.squeeze(axis=0)
