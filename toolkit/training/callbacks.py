"""Training-time callbacks: logging of each reward component and the episode metrics (TensorBoard and a CSV),
and the cap on the policy's spread."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from toolkit.errors import ToolkitError


class EpisodeStatsCallback(BaseCallback):
    """Sums ``info["reward_components"]`` per env and logs one row per finished training episode.

    The CSV (``training_episodes.csv``: timesteps, episode length, collision, each component's sum) is
    what the Fig. 3.5-style training curves are drawn from; it is appended to, so a resumed run extends it.
    """

    def __init__(
        self,
        csv_path: Path,
        components: Sequence[str],
        time_key: str = "time",
        flags: Mapping[str, str] | None = None,
    ) -> None:
        """``flags`` maps a CSV column to the bool ``info`` key read at an episode's end."""
        super().__init__()
        self.csv_path = csv_path
        self.components = tuple(components)
        self.time_key = time_key
        self.flags = dict(flags or {"collided": "collision"})
        self._sums: np.ndarray | None = None
        self._file = None
        self._writer = None

    @property
    def header(self) -> list[str]:
        return ["timesteps", "episode_length", *self.flags, *(f"reward_{c}" for c in self.components)]

    def _on_training_start(self) -> None:
        self._sums = np.zeros((self.training_env.num_envs, len(self.components)))
        new = not self.csv_path.exists() or self.csv_path.stat().st_size == 0
        if not new:
            self._upgrade_log()
        self._file = self.csv_path.open("a", newline="")
        self._writer = csv.writer(self._file)
        if new:
            self._writer.writerow(self.header)

    def _upgrade_log(self) -> None:
        """A log written before a reward component or flag existed gets its column, 0 in the old rows (the
        component was not paid then), so the rows a resumed run appends line up with the header."""
        with self.csv_path.open(newline="") as f:
            rows = list(csv.reader(f))
        header = self.header
        if rows[0] == header:
            return
        old = rows[0]
        unknown = sorted(set(old) - set(header))
        if unknown:
            raise ToolkitError(f"{self.csv_path} has columns {unknown} this run does not log: another run's log")
        index = [old.index(name) if name in old else None for name in header]
        with self.csv_path.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(header)
            writer.writerows([row[i] if i is not None else "0" for i in index] for row in rows[1:])

    def _on_step(self) -> bool:
        assert self._sums is not None and self._writer is not None and self._file is not None
        for i, (info, done) in enumerate(zip(self.locals["infos"], self.locals["dones"], strict=True)):
            comps = info.get("reward_components")
            if comps:
                self._sums[i] += [comps[c] for c in self.components]
            if done:
                length = float(info.get(self.time_key, 0.0))
                flags = [int(bool(info.get(key, False))) for key in self.flags.values()]
                self.logger.record_mean("episode/length", length)
                for column, value in zip(self.flags, flags, strict=True):
                    self.logger.record_mean(f"episode/{column}_rate", float(value))
                for name, value in zip(self.components, self._sums[i], strict=True):
                    self.logger.record_mean(f"reward/{name}", float(value))
                self._writer.writerow([self.num_timesteps, length, *flags, *map(float, self._sums[i])])
                self._sums[i] = 0.0
        return True

    def _on_rollout_end(self) -> None:
        if self._file is not None:
            self._file.flush()

    def _on_training_end(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


class LogStdCap(BaseCallback):
    """Clamps a Gaussian policy's state-independent log σ to at most ``log_std_max`` (``PPOConfig.log_std_max``).

    Applied before each rollout, so every action PPO samples and every log-probability it stores comes from the
    capped policy, and at the end of training, so the saved model is capped too.
    """

    def __init__(self, log_std_max: float) -> None:
        super().__init__()
        self.log_std_max = float(log_std_max)

    def _clamp(self) -> None:
        log_std = getattr(self.model.policy, "log_std", None)
        if not isinstance(log_std, torch.nn.Parameter):
            raise ToolkitError("log_std_max needs a Gaussian policy with a state-independent log_std (a Box action)")
        with torch.no_grad():
            log_std.clamp_(max=self.log_std_max)

    def _on_rollout_start(self) -> None:
        self._clamp()

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self._clamp()
