"""Policies for the recorder: any callable ``obs -> action``.

A policy may also have a ``reset(seed: int) -> None`` method; the recorder calls it before each
episode with that episode's seed. Stateful policies (random, scripted) use it so that an episode's
actions depend only on its seed, so a resumed run records the same episodes as an uninterrupted one.
A policy that reacts to what the env reports besides the observation has an ``observe(info) -> None``
method, which the recorder calls with each step's ``info``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

Policy = Callable[[Any], Any]


class SB3Policy:
    """A Stable-Baselines3 model's action: ``model.predict(obs, deterministic)``, keeping only the action.

    Sampled actions (``deterministic=False``) come from torch's global generator, which ``reset`` seeds with
    the episode seed: a sampled episode then depends only on its seed, not on the worker process or the
    chunk order that recorded it, and a resumed evaluation records what an uninterrupted one would.

    With ``sample_after`` (an ``info`` key, e.g. parking's ``assist_brake``) the policy takes its most likely
    action except on the decision after a step whose ``info`` had that key true, which it samples. A held
    car stands still and its frames repeat, so the most likely action would repeat the held one; a sample
    can get it out, while the other decisions keep the most likely action's caution.

    ``std_scale`` samples with the policy's standard deviation times that factor (a Gaussian policy's
    temperature). It shifts the model's ``log_std`` by ``log(std_scale)`` in place.
    """

    def __init__(
        self, model: Any, deterministic: bool = True, sample_after: str | None = None, std_scale: float = 1.0
    ) -> None:
        if sample_after is not None and not deterministic:
            raise ValueError("sample_after samples some decisions of a deterministic policy; "
                             "with deterministic=False every decision is sampled already")
        if std_scale != 1.0:
            _scale_std(model, std_scale)
        from toolkit.training.inference import greedy_action  # torch and SB3 load only with a model

        self._greedy = greedy_action
        self.model = model
        self.deterministic = deterministic
        self.sample_after = sample_after
        self._sample_next = False

    def reset(self, seed: int) -> None:
        self._sample_next = False
        if not self.deterministic or self.sample_after is not None:
            import torch

            torch.manual_seed(seed)

    def observe(self, info: Mapping[str, Any]) -> None:
        if self.sample_after is not None:
            self._sample_next = bool(info.get(self.sample_after, False))

    def __call__(self, obs: Any) -> Any:
        if self.deterministic and not self._sample_next:
            return self._greedy(self.model, obs)
        action, _state = self.model.predict(obs, deterministic=False)
        return action


def _scale_std(model: Any, std_scale: float) -> None:
    import torch
    from stable_baselines3.common.distributions import DiagGaussianDistribution

    if not std_scale > 0:
        raise ValueError(f"std_scale must be positive, got {std_scale}")
    if not isinstance(getattr(model.policy, "action_dist", None), DiagGaussianDistribution):
        raise ValueError("std_scale needs a policy with a diagonal Gaussian over actions (continuous actions, no gSDE)")
    with torch.no_grad():
        model.policy.log_std += math.log(std_scale)


def sb3_policy(
    model: Any, deterministic: bool = True, sample_after: str | None = None, std_scale: float = 1.0
) -> SB3Policy:
    """Wrap a Stable-Baselines3 model for the recorder.

    Evaluation in the thesis is "in exploitation" (Table 3.4 vs Fig. 3.5), hence deterministic=True.
    """
    return SB3Policy(model, deterministic, sample_after, std_scale)


class RandomPolicy:
    """Uniform random actions from ``action_space``, reseeded per episode from ``(seed, episode seed)``."""

    def __init__(self, action_space: gym.Space, seed: int = 0) -> None:
        self.action_space = action_space
        self.seed = seed
        self.reset(0)

    def reset(self, seed: int) -> None:
        self.action_space.seed(int(np.random.SeedSequence([self.seed, seed]).generate_state(1)[0]))

    def __call__(self, obs: Any) -> Any:
        return self.action_space.sample()


def random_policy(action_space: gym.Space, seed: int = 0) -> RandomPolicy:
    """A baseline that ignores the observation. Note: it seeds ``action_space`` in place."""
    return RandomPolicy(action_space, seed)


class ScriptedPolicy:
    """Plays ``actions`` in order from each episode's start, then repeats the last one (or cycles)."""

    def __init__(self, actions: Sequence[Any], cycle: bool = False) -> None:
        if len(actions) == 0:
            raise ValueError("ScriptedPolicy needs at least one action")
        self.actions = list(actions)
        self.cycle = cycle
        self._step = 0

    def reset(self, seed: int) -> None:
        self._step = 0

    def __call__(self, obs: Any) -> Any:
        index = self._step % len(self.actions) if self.cycle else min(self._step, len(self.actions) - 1)
        self._step += 1
        return self.actions[index]


def constant_policy(action: Any) -> ScriptedPolicy:
    """Always the same action, e.g. 'keep lane' as a do-nothing baseline."""
    return ScriptedPolicy([action])


def scripted_policy(actions: Sequence[Any], cycle: bool = False) -> ScriptedPolicy:
    """A fixed action sequence per episode (tests, demos, hand-made maneuvers)."""
    return ScriptedPolicy(actions, cycle)
