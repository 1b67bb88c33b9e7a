"""PPO hyperparameters; defaults are the thesis's highway settings (§3.2)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from stable_baselines3.common.utils import LinearSchedule

from toolkit.errors import ToolkitError


@dataclass(frozen=True)
class PPOConfig:
    rollout_steps: int = 4096  # §3.2: a policy update every 4096 steps (split over the parallel envs)
    batch_size: int = 128  # §3.2
    gamma: float = 0.997  # §3.2
    ent_coef: float = 0.1  # §3.2
    net_arch: tuple[int, ...] = (64, 64)  # §3.2: highway-env's default 2-layer MLP, 64 units
    learning_rate: float = 3e-4  # SB3 default (the thesis does not change it)
    # None: constant (SB3's default). A value: the rate falls linearly from learning_rate to it over the run,
    # as CleanRL's PPO (anneal_lr, to 0) does; a fine-tune anneals over its own steps.
    learning_rate_end: float | None = None
    n_epochs: int = 10  # SB3 default
    gae_lambda: float = 0.95  # SB3 default
    clip_range: float = 0.2  # SB3 default
    target_kl: float | None = None  # SB3 default: no early stop of an update's epochs on the policy's KL
    # None: SB3's free log σ. A value caps the Gaussian's log σ (per action) before each rollout. On a clipped
    # action an entropy bonus widens σ without bound (every sample past a bound acts alike, so only the bonus
    # moves σ); the parking fine-tunes' throttle σ reached 10-24 on a [-1, 1] action (parking/README.md).
    log_std_max: float | None = None

    def __post_init__(self) -> None:
        for name in ("rollout_steps", "batch_size", "n_epochs"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) <= 0:
                raise ToolkitError(f"{name} must be a positive integer, got {getattr(self, name)!r}")
        if not 0 < self.gamma <= 1:
            raise ToolkitError(f"gamma must be in (0, 1], got {self.gamma}")
        for name in ("learning_rate", "clip_range", "target_kl"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ToolkitError(f"{name} must be positive, got {value!r}")
        if self.log_std_max is not None and not (
            isinstance(self.log_std_max, (int, float)) and math.isfinite(self.log_std_max)):
            raise ToolkitError(f"log_std_max must be a finite number, got {self.log_std_max!r}")
        if self.learning_rate_end is not None and not 0 <= self.learning_rate_end <= self.learning_rate:
            bound = f"[0, learning_rate = {self.learning_rate}]"
            raise ToolkitError(f"learning_rate_end must be in {bound}, got {self.learning_rate_end!r}")

    def with_overrides(self, values: dict[str, Any]) -> PPOConfig:
        """A copy with the fields in ``values`` (e.g. a ``--ppo`` JSON) replaced; unknown names are refused."""
        valid = {f.name for f in fields(self)}
        unknown = sorted(set(values) - valid)
        if unknown:
            raise ToolkitError(f"unknown PPO setting(s) {', '.join(unknown)}; valid: {', '.join(sorted(valid))}")
        try:
            if "net_arch" in values:
                values = {**values, "net_arch": tuple(values["net_arch"])}
            return replace(self, **values)
        except TypeError as exc:
            raise ToolkitError(f"bad PPO settings: {exc}") from None

    def sb3_kwargs(self, n_envs: int) -> dict[str, Any]:
        """SB3's ``n_steps`` is per env: the thesis's 4096 is the rollout over all of them."""
        if self.rollout_steps % n_envs:
            raise ToolkitError(f"rollout_steps {self.rollout_steps} is not divisible by n_envs {n_envs}")
        return {
            "n_steps": self.rollout_steps // n_envs,
            "batch_size": self.batch_size,
            "gamma": self.gamma,
            "ent_coef": self.ent_coef,
            "learning_rate": self.learning_rate
            if self.learning_rate_end is None
            else LinearSchedule(self.learning_rate, self.learning_rate_end, end_fraction=1.0),
            "n_epochs": self.n_epochs,
            "gae_lambda": self.gae_lambda,
            "clip_range": self.clip_range,
            "target_kl": self.target_kl,
            "policy_kwargs": {"net_arch": list(self.net_arch)},
        }

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
