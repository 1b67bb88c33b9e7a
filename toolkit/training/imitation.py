"""Behaviour cloning of a PPO policy on planner demonstrations, before PPO trains it (``--from-demos``).

Plain torch on the policy's own networks (the ``imitation`` package pins older stable-baselines3 and gymnasium
than ours). The actor (features, policy MLP, mean action head) learns the demonstrations' clean labels: the loss
is the squared distance from the mean action to the means that execute as the label once clipped to the action
space, as PPO clips its actions: the label itself inside the bounds, anything beyond a bound the label sits on
(the planner's pedals-off and gear values are -1 or +1), so a mean past a bound still gets a gradient back. The
value net learns the demonstrations' discounted returns (PPO's gamma; an episode's return ends with it, a
timeout's too) by mean squared error. The policy's standard deviation then becomes the clone's own error: per
action element, the root mean square of the clipped mean action's error on the training rows (the Gaussian's
maximum-likelihood sigma for that mean), so PPO's first rollouts sample round the clone instead of at PPO's
initial sigma of 1, which on actions bounded to [-1, 1] would drown it.

About 5% of the episodes (at least one) are held out, picked with the training seed, to report the clipped mean
action's squared error and the value loss on them before and after cloning.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from stable_baselines3 import PPO

from toolkit.errors import ToolkitError
from toolkit.training.demos import Demos, read_demos

HOLDOUT_SHARE = 0.05  # of the episodes: the brief's ~5%, at least one
LEARNING_RATE = 1e-3  # torch.optim.Adam's default, also the imitation package's BC optimiser's


@dataclass(frozen=True)
class CloneResult:
    """What cloning did: the held-out episodes' errors before and after (squared error per action element)."""

    pairs: int
    episodes: int
    held_out: tuple[int, ...]  # the held-out episodes' indices in the demonstrations
    epochs: int
    action_error_before: float
    action_error_after: float
    value_loss_before: float
    value_loss_after: float
    wall_time_s: float

    @property
    def held_out_episodes(self) -> int:
        return len(self.held_out)

    def record(self) -> dict[str, Any]:
        """The run's ``train.json`` entry (``imitation``)."""
        r = asdict(self)
        return {"pairs": self.pairs, "episodes": self.episodes, "held_out_episodes": self.held_out_episodes,
                "bc_epochs": self.epochs, "held_out_action_error_before": r["action_error_before"],
                "held_out_action_error_after": r["action_error_after"], "value_loss_before": r["value_loss_before"],
                "value_loss_after": r["value_loss_after"], "wall_time_s": round(self.wall_time_s, 1)}


def discounted_returns(reward: np.ndarray, episode: np.ndarray, gamma: float) -> np.ndarray:
    """Each row's discounted return to the end of its episode (rows in step order within each episode)."""
    returns = np.empty(len(reward), dtype=np.float64)
    g = 0.0
    for i in range(len(reward) - 1, -1, -1):
        if i == len(reward) - 1 or episode[i + 1] != episode[i]:
            g = 0.0
        g = float(reward[i]) + gamma * g
        returns[i] = g
    return returns


def held_out_episodes(episode: np.ndarray, seed: int) -> np.ndarray:
    """The episodes held out (``HOLDOUT_SHARE`` of them, at least one, one never being all), picked with ``seed``."""
    episodes = np.unique(episode)
    if len(episodes) < 2:
        raise ToolkitError(f"behaviour cloning holds out {HOLDOUT_SHARE:.0%} of the demonstrated episodes (at least "
                           f"one) to measure itself: it needs at least 2 episodes, the demonstrations hold "
                           f"{len(episodes)}")
    n = max(1, math.ceil(HOLDOUT_SHARE * len(episodes)))
    return np.sort(np.random.default_rng(seed).choice(episodes, n, replace=False))


def _mean_action(policy: Any, obs: torch.Tensor) -> torch.Tensor:
    """The actor's mean action before clipping (SB3's ``ActorCriticPolicy`` path to the Gaussian's mean)."""
    features = policy.extract_features(obs, policy.pi_features_extractor)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def _label_loss(mean: torch.Tensor, label: torch.Tensor, low: torch.Tensor, high: torch.Tensor) -> torch.Tensor:
    """Squared distance from ``mean`` to the means that clip to ``label`` (module docstring)."""
    lower = torch.where(label <= low, -math.inf, label)
    upper = torch.where(label >= high, math.inf, label)
    return (mean - torch.clamp(mean, lower, upper)).pow(2).mean()


def _held_out_errors(policy: Any, obs: torch.Tensor, label: torch.Tensor, returns: torch.Tensor, low: torch.Tensor,
                     high: torch.Tensor) -> tuple[float, float]:
    """(squared error of the clipped mean action, value loss) on the held-out rows."""
    with torch.no_grad():
        action = torch.clamp(_mean_action(policy, obs), low, high)
        value = policy.predict_values(obs).squeeze(-1)
    return float(F.mse_loss(action, label)), float(F.mse_loss(value, returns))


SIGMA_FLOOR = 0.05  # a perfect fit must not stop PPO exploring: 5% of the action range's half-width


def clone_sigma(policy: Any, obs: torch.Tensor, label: torch.Tensor, low: torch.Tensor,
                high: torch.Tensor) -> torch.Tensor:
    """Per action element, the RMS error of the clipped mean action on ``obs`` (floored at ``SIGMA_FLOOR``)."""
    with torch.no_grad():
        error = torch.clamp(_mean_action(policy, obs), low, high) - label
    return error.pow(2).mean(dim=0).sqrt().clamp(min=SIGMA_FLOOR)


def clone(model: PPO, demos: Demos, epochs: int, gamma: float, batch_size: int, seed: int) -> CloneResult:
    """Behaviour-clone ``model``'s actor on ``demos``' labels and warm its value net on their returns, in place
    (Adam, minibatches of ``batch_size``, the held-out episodes and the shuffling from ``seed``)."""
    policy = model.policy
    obs_shape, act_shape = policy.observation_space.shape, policy.action_space.shape
    if demos.obs.shape[1:] != obs_shape or demos.action.shape[1:] != act_shape:
        raise ToolkitError(f"demonstrations of observations {demos.obs.shape[1:]} and actions {demos.action.shape[1:]} "
                           f"do not fit a policy of {obs_shape} and {act_shape}")
    t0 = time.perf_counter()
    held = held_out_episodes(demos.episode, seed)
    is_held = torch.as_tensor(np.isin(demos.episode, held))
    obs, label = torch.as_tensor(demos.obs), torch.as_tensor(demos.action)
    returns = torch.as_tensor(discounted_returns(demos.reward, demos.episode, gamma), dtype=torch.float32)
    low, high = (torch.as_tensor(b, dtype=torch.float32) for b in (policy.action_space.low, policy.action_space.high))
    train_rows, held_rows = torch.nonzero(~is_held).squeeze(1), torch.nonzero(is_held).squeeze(1)
    held_data = (obs[held_rows], label[held_rows], returns[held_rows], low, high)

    actor = [*policy.pi_features_extractor.parameters(), *policy.mlp_extractor.policy_net.parameters(),
             *policy.action_net.parameters()]
    critic = [*policy.mlp_extractor.value_net.parameters(), *policy.value_net.parameters()]
    actor_opt, critic_opt = torch.optim.Adam(actor, lr=LEARNING_RATE), torch.optim.Adam(critic, lr=LEARNING_RATE)
    generator = torch.Generator().manual_seed(seed)  # its own stream: PPO's seeded generators stay as they were

    policy.set_training_mode(False)
    action_before, value_before = _held_out_errors(policy, *held_data)
    policy.set_training_mode(True)
    for _ in range(epochs):
        order = train_rows[torch.randperm(len(train_rows), generator=generator)]
        for rows in order.split(batch_size):
            actor_opt.zero_grad()
            _label_loss(_mean_action(policy, obs[rows]), label[rows], low, high).backward()
            actor_opt.step()
            critic_opt.zero_grad()
            F.mse_loss(policy.predict_values(obs[rows]).squeeze(-1), returns[rows]).backward()
            critic_opt.step()
    policy.set_training_mode(False)
    if hasattr(policy, "log_std"):
        policy.log_std.data.copy_(torch.log(clone_sigma(policy, obs[train_rows], label[train_rows], low, high)))
    action_after, value_after = _held_out_errors(policy, *held_data)
    return CloneResult(pairs=demos.pairs, episodes=len(np.unique(demos.episode)), held_out=tuple(int(e) for e in held),
                       epochs=epochs, action_error_before=action_before, action_error_after=action_after,
                       value_loss_before=value_before, value_loss_after=value_after,
                       wall_time_s=time.perf_counter() - t0)


@dataclass(frozen=True)
class DemoCloning:
    """``train``'s warm start for ``--from-demos``: clone a new model on the demonstrations in ``path`` and write
    what it did to ``record`` (JSON), which the run's ``train.json`` then holds (also after a ``--resume``)."""

    path: Path
    epochs: int
    gamma: float
    batch_size: int
    seed: int
    record: Path

    def __call__(self, model: PPO) -> None:
        result = clone(model, read_demos(self.path), self.epochs, self.gamma, self.batch_size, self.seed)
        self.record.write_text(json.dumps({"demos": str(self.path), **result.record()}, indent=2) + "\n")
