"""Replay of failed training scenarios: more practice on the lots a policy still fails.

Not in the thesis. A simple form of Prioritized Level Replay (Jiang, Grefenstette and Rocktäschel, ICML
2021): levels whose episodes went badly are played again more often than a uniform draw would. Here a
level is an episode seed: it fixes the lot (target, parked cars) and the ego's start. An episode that did
not end in success queues its seed; an episode started without an explicit seed replays the oldest queued
one with probability ``probability``, else draws a fresh seed. A seed that fails ``max_plays`` times is
dropped, so lots the policy cannot solve (or no one can) do not take over training.

Only unseeded resets are affected: ``reset(seed=s)`` (evaluation, tests) plays seed ``s`` as always.
"""

from __future__ import annotations

from collections import deque

import numpy as np


class FailedScenarioReplay:
    """Chooses each unseeded episode's seed; is told each episode's outcome."""

    def __init__(self, probability: float, capacity: int, max_plays: int) -> None:
        self.probability = probability
        self.max_plays = max_plays
        self._queue: deque[tuple[int, int]] = deque(maxlen=capacity)  # (seed, times played)
        self._rng: np.random.Generator | None = None
        self._current: tuple[int, int] | None = None
        self.replayed = False  # whether the current episode is a replay

    def __len__(self) -> int:
        return len(self._queue)

    def episode_seed(self, seed: int | None) -> int:
        """The seed the episode plays: ``seed`` itself when given (it also seeds the draws that follow)."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            self._current, self.replayed = (seed, 1), False
            return seed
        if self._rng is None:
            self._rng = np.random.default_rng()
        if self._queue and self._rng.random() < self.probability:
            chosen, plays = self._queue.popleft()
            self._current, self.replayed = (chosen, plays + 1), True
            return chosen
        fresh = int(self._rng.integers(2**62))
        self._current, self.replayed = (fresh, 1), False
        return fresh

    def record(self, success: bool) -> None:
        """The current episode's outcome: a failure queues its seed unless it has had ``max_plays`` plays."""
        if self._current is not None and not success and self._current[1] < self.max_plays:
            self._queue.append(self._current)
        self._current = None
