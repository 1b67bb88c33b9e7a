"""Curriculum learning of thesis §4.2.1 as a configurable object, plus an SB3 callback that drives it.

Phases (``parking.config.THESIS_PHASES``): 1 - no NPVs, collisions free; 2 - 0-20 NPVs, collision -0.1
non-terminal; 3 - collisions terminal at -1. The switch is a performance criterion, not a step count (§4.1:
"we did not set a predefined number of steps for each stage but adopted a performance criterion"): the
success rate over the last ``window`` episodes of the current phase reaching ``success_threshold``.

Envs take a new phase at their next ``reset()`` (``ParkingEnv.set_phase``), so no episode changes rules
half-way; episodes still finishing under the old phase are not counted for the new one.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from parking.config import THESIS_PHASES, CurriculumPhase, check_phase
from parking.errors import ParkingConfigError
from parking.scenes import SceneStage

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PhaseSwitch:
    """One logged phase change."""

    from_phase: int
    to_phase: int
    episodes_in_phase: int
    success_rate: float
    timesteps: int | None = None


@dataclass
class Curriculum:
    """Phase state and the success-rate-over-a-window switch rule (the CARLA lots' phases or a §4.1 scene's
    stages, ``parking.scenes``: 99.5% success there, ``SCENE_SUCCESS_THRESHOLD``)."""

    phases: tuple[CurriculumPhase, ...] | tuple[SceneStage, ...] = THESIS_PHASES
    # Design choice: §4.2.2 switched after phase 1 reached ~100% (Fig. 4.14a), §4.1 at > 99.5%; a stochastic
    # PPO policy rarely shows 100% over a window, so 95% over 100 episodes is the default.
    success_threshold: float = 0.95
    window: int = 100
    phase: int = 1
    history: list[PhaseSwitch] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.phases:
            raise ParkingConfigError("a curriculum needs at least one phase")
        check_phase(self.phase, len(self.phases))
        if not 0.0 < self.success_threshold <= 1.0:
            raise ParkingConfigError(f"success_threshold must be in (0, 1], got {self.success_threshold}")
        if self.window < 1:
            raise ParkingConfigError(f"window must be >= 1, got {self.window}")
        self._recent: deque[bool] = deque(maxlen=self.window)
        self._episodes_in_phase = 0

    @property
    def n_phases(self) -> int:
        """Number of phases."""
        return len(self.phases)

    @property
    def current(self) -> CurriculumPhase | SceneStage:
        """The active phase object."""
        return self.phases[self.phase - 1]

    @property
    def is_final(self) -> bool:
        """Whether the last phase is active."""
        return self.phase == self.n_phases

    @property
    def success_rate(self) -> float:
        """Success rate over the window (0 until an episode was recorded)."""
        return sum(self._recent) / len(self._recent) if self._recent else 0.0

    def record(self, success: bool, timesteps: int | None = None) -> bool:
        """Count one finished episode of the current phase; returns True when this switched the phase."""
        self._recent.append(bool(success))
        self._episodes_in_phase += 1
        if self.is_final or len(self._recent) < self.window or self.success_rate < self.success_threshold:
            return False
        self.set_phase(self.phase + 1, timesteps)
        return True

    def set_phase(self, phase: int, timesteps: int | None = None) -> None:
        """Jump to ``phase`` (1-based), logging the switch and clearing the window."""
        check_phase(phase, self.n_phases)
        if phase == self.phase:
            return
        switch = PhaseSwitch(self.phase, phase, self._episodes_in_phase, self.success_rate, timesteps)
        self.history.append(switch)
        log.info("curriculum: phase %d -> %d after %d episodes (success rate %.3f, timesteps %s)",
                 switch.from_phase, switch.to_phase, switch.episodes_in_phase, switch.success_rate, timesteps)
        self.phase = phase
        self._recent.clear()
        self._episodes_in_phase = 0


class CurriculumCallback(BaseCallback):
    """Drives a :class:`Curriculum` from SB3 training: reads ``is_success`` at episode ends, and on a switch
    calls ``set_phase`` on every env through ``VecEnv.env_method``. Logs ``curriculum/phase`` and
    ``curriculum/success_rate`` to the SB3 logger (TensorBoard) at every rollout end.
    """

    def __init__(self, curriculum: Curriculum | None = None, verbose: int = 1) -> None:
        super().__init__(verbose)
        self.curriculum = curriculum or Curriculum()

    def _on_training_start(self) -> None:
        self.training_env.env_method("set_phase", self.curriculum.phase)

    def _on_step(self) -> bool:
        infos: list[dict[str, Any]] = self.locals.get("infos", [])
        dones = self.locals.get("dones", [])
        for done, info in zip(dones, infos, strict=False):
            if not done or "is_success" not in info:
                continue
            if info.get("phase", self.curriculum.phase) != self.curriculum.phase:
                continue  # an episode begun before the last switch
            if self.curriculum.record(bool(info["is_success"]), self.num_timesteps):
                sw = self.curriculum.history[-1]
                self.training_env.env_method("set_phase", self.curriculum.phase)
                self.logger.record("curriculum/phase", self.curriculum.phase)
                if self.verbose:
                    print(f"[curriculum] phase {sw.from_phase} -> {sw.to_phase} at {self.num_timesteps} steps "
                          f"(success {sw.success_rate:.2f} over {self.curriculum.window} episodes)")
        return True

    def _on_rollout_end(self) -> None:
        self.logger.record("curriculum/phase", self.curriculum.phase)
        self.logger.record("curriculum/success_rate", self.curriculum.success_rate)
