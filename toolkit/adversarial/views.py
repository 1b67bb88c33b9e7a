"""Single-agent gymnasium views of a multi-agent scene: one side learns, the others act from frozen policies.

§5.1 trains one agent at a time ("in each phase, only one agent is trained, so to prevent non-stationary
conditions"): phase 1 trains A with V frozen, phase 2 V with A frozen. The frozen side's SB3 policy lives inside
the env (in its process), so SB3 PPO trains the other side in ``SubprocVecEnv`` like any gymnasium env.
Scene-agnostic: any PettingZoo ParallelEnv whose agents all act until the scene ends the episode.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
from pettingzoo import ParallelEnv
from stable_baselines3.common.base_class import BaseAlgorithm

from toolkit.errors import ToolkitError
from toolkit.training.inference import greedy_action
from toolkit.training.trainer import load_model


def load_frozen(path: str | Path, observation_space: gym.Space, action_space: gym.Space, agent: str) -> BaseAlgorithm:
    """Load an SB3 model for ``agent`` and freeze it: eval mode, no gradients; refuse one of other spaces."""
    model = load_model(path)
    if model.observation_space != observation_space or model.action_space != action_space:
        raise ToolkitError(
            f"model {path} does not fit agent {agent!r}: it takes {model.observation_space} and acts in "
            f"{model.action_space}, the agent observes {observation_space} and acts in {action_space}"
        )
    model.policy.set_training_mode(False)
    model.policy.requires_grad_(False)
    return model


class FrozenOthersEnv(gym.Env):
    """One agent of a ParallelEnv as a gymnasium env; every other agent acts from a frozen SB3 model loaded in
    this process.

    ``frozen`` maps each other agent to its model file (all of them: an agent without a policy cannot act).
    reward, terminated, truncated and info are the learner's; the episode ends when the scene ends it for the
    learner. The frozen models are never trained: their parameters are in eval mode with ``requires_grad`` off.
    ``others_info`` adds ``info["others"]``, each frozen agent's own info, for evaluations that report both sides
    of one episode (off in training: every step's info crosses a pipe in ``SubprocVecEnv``).
    """

    def __init__(
        self,
        scene: ParallelEnv,
        learner: str,
        frozen: Mapping[str, str | Path],
        deterministic: bool = True,
        others_info: bool = False,
    ) -> None:
        agents = list(scene.possible_agents)
        if learner not in agents:
            raise ToolkitError(f"learner {learner!r} is not an agent of the scene; its agents: {', '.join(agents)}")
        others = set(agents) - {learner}
        missing, unknown = sorted(others - set(frozen)), sorted(set(frozen) - others)
        if missing or unknown:
            raise ToolkitError(
                f"frozen must give a model for each agent but the learner ({', '.join(sorted(others))}); "
                + (f"missing: {', '.join(missing)}" if missing else f"not frozen agents: {', '.join(unknown)}")
            )
        self.scene = scene
        self.learner = learner
        self.deterministic = deterministic
        self.others_info = others_info
        self.observation_space = scene.observation_space(learner)
        self.action_space = scene.action_space(learner)
        self.metadata = dict(getattr(scene, "metadata", {}))
        self.render_mode = getattr(scene, "render_mode", None)
        self.models = {
            agent: load_frozen(frozen[agent], scene.observation_space(agent), scene.action_space(agent), agent)
            for agent in agents if agent != learner
        }
        self._observations: dict[str, Any] = {}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        observations, infos = self.scene.reset(seed=seed, options=options)
        self._observations = observations
        return observations[self.learner], infos[self.learner]

    def step(self, action: Any):
        live = self.scene.agents
        if self.learner not in live:
            raise RuntimeError("step() after the episode ended (terminated or truncated): call reset() first")
        actions = {self.learner: action}
        for agent, model in self.models.items():
            if agent in live:
                obs = self._observations[agent]
                actions[agent] = (greedy_action(model, obs) if self.deterministic
                                  else model.predict(obs, deterministic=False)[0])
        observations, rewards, terminations, truncations, infos = self.scene.step(actions)
        self._observations = observations
        me = self.learner
        info = infos[me]
        if self.others_info:
            info = {**info, "others": {agent: infos[agent] for agent in self.models if agent in infos}}
        return observations[me], float(rewards[me]), bool(terminations[me]), bool(truncations[me]), info

    def render(self):
        return self.scene.render()

    def close(self) -> None:
        self.scene.close()
