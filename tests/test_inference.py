"""``greedy_action`` is ``predict(deterministic=True)`` bit for bit, on the committed victim and a fresh adversary,
and falls back to ``predict`` where it cannot take the actor's mean."""

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO

import parking
from parking.adversarial import ADVERSARY, VICTIM, VICTIM_RECIPE
from toolkit.experiments.adversarial_parking import COMMITTED_VICTIM
from toolkit.training.inference import greedy_action, has_fast_mean
from toolkit.training.trainer import load_model


def observations(env, n, seed=0):
    """``n`` observations of random drives, episodes reset as they end."""
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    out = []
    for i in range(n):
        out.append(obs)
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            obs, _ = env.reset(seed=seed + i + 1)
    return out


def test_greedy_action_equals_predict_bit_for_bit_on_the_victim_and_an_adversary():
    victim = load_model(COMMITTED_VICTIM)
    env = gym.make(parking.ENV_IDS["perpendicular"], overrides=VICTIM_RECIPE, observation_mode="ego_frame")
    probe = gym.make(parking.ADVERSARIAL_ENV_ID, learner=ADVERSARY, frozen={VICTIM: str(COMMITTED_VICTIM)})
    adversary = PPO("MlpPolicy", probe, seed=0, device="cpu")
    for model, source in ((victim, env), (adversary, probe)):
        assert not has_fast_mean(model) or not model.policy.training  # a fresh policy trains: predict first
        for obs in observations(source, 150):
            expected = model.predict(obs, deterministic=True)[0]
            assert has_fast_mean(model)  # predict left it in eval mode: the fast path from here on
            got = greedy_action(model, obs)
            assert got.dtype == expected.dtype and np.array_equal(got, expected)
        batch = np.stack(observations(source, 8, seed=1))  # a batch keeps its batch dimension, as in predict
        assert np.array_equal(greedy_action(model, batch), model.predict(batch, deterministic=True)[0])
    env.close()
    probe.close()


def test_a_policy_in_training_mode_or_over_discrete_actions_goes_through_predict():
    env = gym.make("CartPole-v1")
    model = PPO("MlpPolicy", env, seed=0, device="cpu")
    assert not has_fast_mean(model)
    obs, _ = env.reset(seed=0)
    assert greedy_action(model, obs) == model.predict(obs, deterministic=True)[0]
    victim = load_model(COMMITTED_VICTIM)
    victim.policy.set_training_mode(True)
    assert not has_fast_mean(victim)


def test_the_layer_path_follows_weights_changed_after_its_first_call_and_a_relu_actor():
    """The fast path calls the actor's own parameters: weights changed in place (a training step, a load) act at
    once, and a ReLU actor acts as predict does."""
    import torch

    env = gym.make("Pendulum-v1")
    for kwargs in ({}, {"activation_fn": torch.nn.ReLU, "net_arch": [32, 16]}):
        model = PPO("MlpPolicy", env, seed=0, device="cpu", policy_kwargs=kwargs)
        obs = np.stack(observations(env, 20))
        model.predict(obs[0], deterministic=True)  # eval mode, as every frozen model is
        assert np.array_equal(greedy_action(model, obs), model.predict(obs, deterministic=True)[0])
        with torch.no_grad():
            model.policy.action_net.weight.add_(0.5)
        changed = greedy_action(model, obs)
        assert np.array_equal(changed, model.predict(obs, deterministic=True)[0])
        assert not np.array_equal(changed, greedy_action(load_model_like(model), obs))
    env.close()


def load_model_like(model):
    """A fresh policy of ``model``'s spaces and kwargs (its original seed-0 weights)."""
    fresh = PPO("MlpPolicy", model.env, seed=0, device="cpu", policy_kwargs=model.policy_kwargs)
    fresh.policy.set_training_mode(False)
    return fresh
