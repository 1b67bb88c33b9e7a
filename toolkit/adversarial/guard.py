"""A forgetting guard for phase 2: hardening V against A must not cost V its original task.

The thesis's baseline-adversary fine-tune lost 3.6 points of no-adversary success (Table 5.2: 96.98% -> 93.36%).
While V is re-trained, :class:`ForgettingGuard` re-evaluates it every ``every`` rollouts on held-out lots of its
original ODD (no adversary; lots disjoint from the test lots) and compares it with the pre-trained V on the same
lots. A check within ``tolerance`` of the reference keeps the parameters as the last good ones; a check below
rolls V back to them. Training ends on the last good parameters, so the saved V never scored below the reference
by more than ``tolerance`` on the guard's lots. Every check is kept in ``checks``, written as it is made to the
phase's ``guard.json`` (a resumed phase appends to it) and at the end to ``phase.json``.

The guard leaves training's random streams alone: loading the reference model (SB3's ``PPO.load`` re-seeds the
global generators with the saved model's seed) and every check run with the generators' states kept, so a guard
that never rolls back trains the V the unguarded phase trains, bit for bit.

The guard's own noise: with ``episodes`` lots a check's success rate has a binomial error (about ±2 points at
300 lots near 97%); the same lots for every check and for the reference make the comparison paired.
"""

from __future__ import annotations

import copy
import json
import random
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from toolkit.errors import ToolkitError

GUARD_BASE_SEED = 3_000_000  # the guard's lots: disjoint from the test lots (1,000,000+) and validation (2,000,000+)


@dataclass(frozen=True)
class GuardSpec:
    """Where and how often the guard evaluates V: its single-agent env (``env_id``, ``env_kwargs``), the metric
    key of a success in ``info`` and the budget."""

    env_id: str
    env_kwargs: Mapping[str, Any]
    success_key: str = "is_success"
    episodes: int = 300
    every: int = 5  # rollouts between checks
    tolerance: float = 0.01  # the issue: "never drops more than 1 point below the pre-trained agent's"
    base_seed: int = GUARD_BASE_SEED

    def __post_init__(self) -> None:
        if self.episodes < 1 or self.every < 1:
            raise ToolkitError(f"the forgetting guard needs episodes >= 1 and every >= 1, got {self.episodes}, "
                               f"{self.every}")
        if not 0 <= self.tolerance < 1:
            raise ToolkitError(f"the forgetting guard's tolerance is a rate in [0, 1), got {self.tolerance}")


@contextmanager
def kept_random_state() -> Iterator[None]:
    """Python's, numpy's and torch's global generators as they were before the block."""
    import numpy as np
    import torch

    states = random.getstate(), np.random.get_state(), torch.get_rng_state()
    cuda = torch.cuda.get_rng_state_all() if torch.cuda.is_initialized() else None
    try:
        yield
    finally:
        random.setstate(states[0])
        np.random.set_state(states[1])
        torch.set_rng_state(states[2])
        if cuda is not None:
            torch.cuda.set_rng_state_all(cuda)


def success_rate(model: Any, spec: GuardSpec) -> float:
    """Greedy success rate of ``model``'s policy on the guard's lots."""
    import gymnasium as gym

    from toolkit.training.trainer import import_env_package

    import_env_package(spec.env_id)
    env = gym.make(spec.env_id, **spec.env_kwargs)
    successes = 0
    try:
        for i in range(spec.episodes):
            obs, _ = env.reset(seed=spec.base_seed + i)
            done = False
            info: dict[str, Any] = {}
            while not done:
                action, _ = model.predict(obs, deterministic=True)
                obs, _, terminated, truncated, info = env.step(action)
                done = terminated or truncated
            successes += bool(info.get(spec.success_key, False))
    finally:
        env.close()
    return successes / spec.episodes


class ForgettingGuard(BaseCallback):
    """Rolls V back to its last good parameters when a check falls below the reference by more than the
    tolerance; training ends on the last good ones."""

    def __init__(self, spec: GuardSpec, reference_model: Path, log: Path | None = None, resume: bool = False) -> None:
        super().__init__()
        self.spec = spec
        self.reference_model = reference_model  # the pre-trained V: the reference, also after a --resume
        self.reference: float | None = None
        self.log = log  # every check as it is made, so a killed phase's checks survive its --resume
        self.checks: list[dict[str, Any]] = (json.loads(log.read_text())["checks"]
                                             if resume and log is not None and log.is_file() else [])
        self._good: dict[str, Any] | None = None
        self._rollouts = 0

    def _on_training_start(self) -> None:
        """The reference from the pre-trained model's file (a resumed phase starts from a fine-tuned checkpoint,
        which must not become its own reference); the parameters training starts from are the first good ones."""
        from toolkit.training.trainer import load_model

        with kept_random_state():
            self.reference = success_rate(load_model(self.reference_model), self.spec)
        self._append({"timesteps": int(self.num_timesteps), "success": self.reference, "kept": True,
                      "start": True})
        self._good = copy.deepcopy(self.model.policy.state_dict())

    def _append(self, check: dict[str, Any]) -> None:
        self.checks.append(check)
        if self.log is not None:
            self.log.parent.mkdir(parents=True, exist_ok=True)
            self.log.write_text(json.dumps(self.record(), indent=2) + "\n")

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        self._rollouts += 1
        if self._rollouts % self.spec.every == 0:
            self.check()

    def check(self) -> bool:
        """Evaluate now; keep the parameters or roll back. True when kept."""
        assert self.reference is not None
        with kept_random_state():
            rate = success_rate(self.model, self.spec)
        kept = rate >= self.reference - self.spec.tolerance
        if kept:
            self._good = copy.deepcopy(self.model.policy.state_dict())
        else:
            assert self._good is not None
            self.model.policy.load_state_dict(self._good)
        self._append({"timesteps": int(self.num_timesteps), "success": rate, "kept": kept})
        return kept

    def _on_training_end(self) -> None:
        """A last check, so the saved V is one the guard accepted."""
        if self.checks and self.checks[-1]["timesteps"] != self.num_timesteps:
            self.check()

    def record(self) -> dict[str, Any]:
        return {"reference_success": self.reference, "episodes": self.spec.episodes, "every": self.spec.every,
                "tolerance": self.spec.tolerance, "checks": self.checks,
                "rollbacks": sum(not c["kept"] for c in self.checks),
                "starts": sum(bool(c.get("start")) for c in self.checks)}  # 1 + the phase's resumes
