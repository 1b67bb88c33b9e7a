"""Training-time callbacks: logging of each reward component and the episode metrics (TensorBoard and a CSV),
progress lines for logs, pruned checkpoints, and the cap on the policy's spread."""

from __future__ import annotations

import csv
import json
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TextIO

import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

from toolkit.errors import ToolkitError
from toolkit.progress import duration


class EpisodeStatsCallback(BaseCallback):
    """Sums ``info["reward_components"]`` per env and logs one row per finished training episode.

    The CSV (``training_episodes.csv``: timesteps, episode length, collision, each component's sum) is
    what the Fig. 3.5-style training curves are drawn from; it is appended to, so a resumed run extends it.
    Rows past the step training starts from are dropped first: after a kill, a resume from the last
    checkpoint replays those steps, and their old rows would be counted twice, out of order.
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
            self._drop_rows_after(self.num_timesteps)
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

    def _drop_rows_after(self, timesteps: int) -> None:
        with self.csv_path.open(newline="") as f:
            header, *rows = list(csv.reader(f))
        kept = [row for row in rows if row and int(float(row[0])) <= timesteps]
        if len(kept) != len(rows):
            with self.csv_path.open("w", newline="") as f:
                writer = csv.writer(f)
                writer.writerow(header)
                writer.writerows(kept)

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


class ProgressLog(BaseCallback):
    """One line per rollout (at most one per ``interval_s``) for runs whose output is a log, not a terminal.

    Steps done of the target, steps/s, episodes, the mean return and each flag's rate over the episodes since
    the last line, and the time left at the current pace.
    """

    def __init__(self, label: str, total: int, flags: Mapping[str, str], interval_s: float = 30.0,
                 stream: TextIO | None = None) -> None:
        super().__init__()
        self.label, self.total, self.flags, self.interval_s = label, total, dict(flags), interval_s
        self.stream = stream
        self._start_steps = 0
        self._t0 = self._last = 0.0
        self._episodes = 0
        self._returns: list[float] = []
        self._flag_counts = dict.fromkeys(self.flags, 0)

    def _on_training_start(self) -> None:
        self._start_steps = self.num_timesteps
        self._t0 = self._last = time.perf_counter()

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
            if done:
                self._episodes += 1
                if "episode" in info:  # Monitor's summary of the finished episode
                    self._returns.append(float(info["episode"]["r"]))
                for column, key in self.flags.items():
                    self._flag_counts[column] += bool(info.get(key, False))
        return True

    def _on_rollout_end(self) -> None:
        now = time.perf_counter()
        if now - self._last >= self.interval_s or self.num_timesteps >= self.total:
            self._write(now)

    def _write(self, now: float) -> None:
        done = self.num_timesteps - self._start_steps
        rate = done / max(now - self._t0, 1e-9)
        parts = [f"{self.num_timesteps}/{self.total} steps ({100 * self.num_timesteps / self.total:.0f}%)",
                 f"{rate:.0f} steps/s", f"{self._episodes} episodes"]
        if self._returns:
            parts.append(f"mean return {sum(self._returns) / len(self._returns):.2f}")
        for column, count in self._flag_counts.items():
            if self._episodes:
                parts.append(f"{column} {100 * count / self._episodes:.1f}%")
        left = max(self.total - self.num_timesteps, 0) / max(rate, 1e-9)
        parts.append(f"ETA {duration(left)}")
        print(f"toolkit: {self.label}: " + ", ".join(parts), file=self.stream or sys.stderr, flush=True)
        self._last = now
        self._episodes, self._returns = 0, []
        self._flag_counts = dict.fromkeys(self.flags, 0)


class PrunedCheckpoints(BaseCallback):
    """Saves a checkpoint every ``every`` steps, between rollouts, and keeps only the last ``keep`` and the best one.

    Between rollouts (as the next one starts, after the update of the last): a resumed run then trains whole
    rollouts to its target, ending where the uninterrupted run ends, with every update it made. A checkpoint
    inside a rollout made the resumed run train up to a rollout more. ``every`` is a whole number of rollouts
    (``train`` rounds it up), so the checkpoints' steps do not depend on where a run was resumed.

    "Best" is the highest mean return of the last 100 training episodes at save time (SB3's episode buffer);
    scores are kept in ``scores.json`` beside the checkpoints, so a resumed run prunes the same way. A
    default 10M-step parking run keeps ``keep + 1`` files of 11 MB instead of 500.
    """

    SCORES = "scores.json"

    def __init__(self, folder: Path, every: int, keep: int = 2, prefix: str = "ppo") -> None:
        super().__init__()
        if keep < 1:
            raise ToolkitError(f"keep must be at least 1 checkpoint, got {keep}")
        self.folder, self.every, self.keep, self.prefix = folder, every, keep, prefix
        self._next = 0

    def _on_training_start(self) -> None:
        self._next = (self.num_timesteps // self.every + 1) * self.every

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self._next:
            self.save(self.model)
            self._next = (self.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        return True

    def save(self, model: BaseAlgorithm) -> Path:
        """Save ``model`` now (also the final one, so a longer ``--resume`` goes on from it) and prune."""
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / f"{self.prefix}_{model.num_timesteps}_steps.zip"
        model.save(path)
        scores_file = self.folder / self.SCORES
        scores = json.loads(scores_file.read_text()) if scores_file.is_file() else {}
        buffer = model.ep_info_buffer or []
        scores[path.name] = float(np.mean([e["r"] for e in buffer])) if len(buffer) else None
        present = sorted((p for p in self.folder.glob(f"{self.prefix}_*_steps.zip")), key=_steps_of)
        keep = set(present[-self.keep:])
        scored = [p for p in present if scores.get(p.name) is not None]
        if scored:
            keep.add(max(scored, key=lambda p: scores[p.name]))
        for old in present:
            if old not in keep:
                old.unlink()
                scores.pop(old.name, None)
        scores_file.write_text(json.dumps(scores, indent=2) + "\n")
        return path


def _steps_of(path: Path) -> int:
    return int(path.stem.split("_")[1])
