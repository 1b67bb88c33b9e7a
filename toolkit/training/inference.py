"""A policy's most likely action without SB3 ``predict``'s per-call overhead.

``predict`` switches every module to eval mode (a recursive ``train(False)``) and builds a torch ``Normal`` on
every call; for a frozen adversary or an evaluated victim, stepped once per decision, that is about a third of
the policy's cost. For a PPO policy with a diagonal Gaussian over a ``Box``, the most likely action is the
actor's mean, clipped to the space as ``predict`` clips it: the same operations on the same tensors, so the
same action bit for bit (``tests/test_inference.py``). Any other policy goes through ``predict``.

Where the actor is a plain stack of ``Linear`` layers and elementwise activations over a flattened ``Box``
(every MLP policy here), the layers are called as the functions their modules call (``F.linear``,
``torch.tanh``, ...) on the modules' own parameters: the same kernels on the same tensors, without
``nn.Module.__call__``'s hooks and attribute lookups, which cost as much as the arithmetic for one observation.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.utils import is_vectorized_observation
from torch import nn

# The activation modules whose forward is one elementwise function of the input (torch's own definitions).
_ACTIVATIONS = {nn.Tanh: torch.tanh, nn.ReLU: torch.relu, nn.Sigmoid: torch.sigmoid}


def has_fast_mean(model: Any) -> bool:
    """Whether ``greedy_action`` can take the actor's mean directly (else it calls ``predict``): a PPO Gaussian
    policy over a ``Box``, in eval mode (which ``predict`` would set; a module in training mode may differ)."""
    policy = getattr(model, "policy", None)
    return (isinstance(policy, ActorCriticPolicy) and not policy.training
            and isinstance(policy.action_dist, DiagGaussianDistribution)
            and isinstance(policy.action_space, spaces.Box) and not policy.squash_output
            and isinstance(policy.observation_space, spaces.Box))


def _actor_layers(policy: ActorCriticPolicy) -> list | None:
    """The actor as (function, weight, bias) steps from the flattened observation to the action mean, or None
    where it is not a plain Linear/activation stack (then the modules are called). The parameters are the
    modules' own tensors, not copies, so a policy trained after this still acts with its current weights."""
    if not isinstance(policy.pi_features_extractor, FlattenExtractor) or (
            policy.normalize_images and is_image_space(policy.observation_space)):  # preprocess_obs would scale
        return None
    steps = []
    for module in (*policy.mlp_extractor.policy_net, policy.action_net):
        if type(module) is nn.Linear:
            steps.append((F.linear, module.weight, module.bias))
        elif type(module) in _ACTIVATIONS:
            steps.append((_ACTIVATIONS[type(module)], None, None))
        else:
            return None
    return steps


def greedy_action(model: Any, obs: Any) -> np.ndarray:
    """``model.predict(obs, deterministic=True)[0]``, faster where it can be (``predict`` itself puts the policy
    in eval mode, so from the second call on a model that nothing trains takes the fast path)."""
    if not has_fast_mean(model):
        return model.predict(obs, deterministic=True)[0]
    policy = model.policy
    layers = policy.__dict__.get("_greedy_layers", False)
    if layers is False:
        layers = policy.__dict__["_greedy_layers"] = _actor_layers(policy)
    space = policy.action_space
    if layers is None:
        obs_tensor, vectorized = policy.obs_to_tensor(obs)
        with torch.no_grad():
            features = policy.extract_features(obs_tensor, policy.pi_features_extractor)
            mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
    else:  # obs_to_tensor, preprocess_obs of a Box and FlattenExtractor's nn.Flatten, without their overhead
        obs = np.asarray(obs)
        vectorized = is_vectorized_observation(obs, policy.observation_space)
        mean = torch.as_tensor(obs.reshape((-1, *policy.observation_space.shape)),
                               device=policy.action_net.weight.device).float().flatten(1)
        with torch.no_grad():
            for function, weight, bias in layers:
                mean = function(mean) if weight is None else function(mean, weight, bias)
    actions = mean.cpu().numpy().reshape((-1, *space.shape))
    actions = np.minimum(np.maximum(actions, space.low), space.high)  # np.clip, without its wrapper's overhead
    return actions if vectorized else actions.squeeze(axis=0)
