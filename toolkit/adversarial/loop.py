"""The two-phase adversarial training cycle (thesis Fig. 5.2 and Fig. 5.4), one loop for every scene.

Phase 1 trains the adversary A (from a random initialisation) against the frozen victim V until A's stop rule
holds (e.g. V collides in 30% of the last 200 episodes) or its step budget is spent; phase 2 fine-tunes V
against the frozen A, with V's reward unchanged, until V's stop rule holds (e.g. V's collision rate low again,
or, for parking, V's success ≥ 70%) or its budget is spent. The cycle repeats ``cycles`` times; it ends early
when V's rule already holds in the first window of a later phase 2 (V was robust to the new A before learning
anything from it: Fig. 5.4's robustness check, skipped on the first pass).

Only one side learns at a time (§5.1), through the scene's registered single-agent view
(``toolkit.adversarial.views.FrozenOthersEnv``), so each phase is an ordinary ``toolkit.training.train`` run
with its checkpoints, training log and ``--resume``. Folder layout::

    <out>/cycle<c>/adversary/   model.zip, training_episodes.csv, checkpoints/, phase.json
    <out>/cycle<c>/victim/      the same for V's fine-tune

A phase with its ``phase.json`` is done and is not trained again; one without resumes from its checkpoint.
"""

from __future__ import annotations

import json
import sys
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from toolkit.adversarial.guard import ForgettingGuard, GuardSpec
from toolkit.errors import ToolkitError
from toolkit.runinfo import git_commit
from toolkit.training import PPOConfig, train
from toolkit.training.callbacks import EpisodeStatsCallback
from toolkit.training.trainer import CHECKPOINT_EVERY, whole_rollouts

PHASE_FILE = "phase.json"
GUARD_FILE = "guard.json"  # the forgetting guard's checks as they are made (toolkit.adversarial.guard)


@dataclass(frozen=True)
class StopRule:
    """A phase is over when ``info[key]`` at episode ends averages at least (``above``) or at most ``threshold``
    over the last ``window`` training episodes."""

    key: str
    threshold: float
    window: int = 200
    above: bool = True

    def __post_init__(self) -> None:
        if self.window < 1:
            raise ToolkitError(f"stop rule window must be at least 1 episode, got {self.window}")
        if not 0 <= self.threshold <= 1:
            raise ToolkitError(f"stop rule threshold is a rate in [0, 1], got {self.threshold}")

    def holds(self, rate: float) -> bool:
        return rate >= self.threshold if self.above else rate <= self.threshold

    def describe(self) -> str:
        return f"{self.key} rate {'>=' if self.above else '<='} {self.threshold:g} over {self.window} episodes"


@dataclass(frozen=True)
class Side:
    """One side of the cycle: its agent id in the scene, PPO settings, step budget per phase and stop rule."""

    agent: str
    ppo: PPOConfig
    timesteps: int
    stop: StopRule | None = None
    reward_components: tuple[str, ...] = ()
    flags: Mapping[str, str] = field(default_factory=lambda: {"collided": "collision"})
    guard: GuardSpec | None = None  # V's forgetting guard (toolkit.adversarial.guard) while it is re-trained


@dataclass(frozen=True)
class Cycle:
    """What the loop needs of a scene: its registered view id and config, and the two sides."""

    env_id: str
    scene_config: Mapping[str, Any]
    victim: Side
    adversary: Side
    cycles: int = 1
    n_envs: int = 4
    in_process: bool = False  # light simulators (pymunk) step faster without subprocesses

    def __post_init__(self) -> None:
        if self.cycles < 1:
            raise ToolkitError(f"--cycles must be at least 1, got {self.cycles}")
        if self.victim.timesteps == 0 and self.cycles > 1:
            raise ToolkitError("a victim step budget of 0 trains the adversary only: it allows 1 cycle, "
                               f"got {self.cycles}")


@dataclass(frozen=True)
class PhaseResult:
    cycle: int
    learner: str
    model: str
    timesteps: int
    stopped_by_rule: bool
    final_rate: float | None
    wall_time_s: float

    @classmethod
    def read(cls, path: Path) -> PhaseResult:
        """From a ``phase.json`` (which also records the frozen models, source model and rule)."""
        values = json.loads(path.read_text())
        return cls(**{name: values[name] for name in cls.__dataclass_fields__})


class StopOnRate(BaseCallback):
    """Ends ``learn`` when a :class:`StopRule` holds over the last ``window`` finished episodes."""

    def __init__(self, rule: StopRule) -> None:
        super().__init__()
        self.rule = rule
        self.recent: deque[float] = deque(maxlen=rule.window)
        self.met = False
        self.met_in_first_window = False
        self._episodes = 0

    @property
    def rate(self) -> float | None:
        return sum(self.recent) / len(self.recent) if self.recent else None

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
            if done:
                self.recent.append(float(bool(info.get(self.rule.key, False))))
                self._episodes += 1
        if len(self.recent) == self.rule.window and self.rule.holds(self.rate):
            self.met = True
            self.met_in_first_window = self._episodes <= self.rule.window + len(self.locals["dones"])
            return False
        return True


def run_cycles(cycle: Cycle, victim_model: Path, out: Path, *, seed: int = 0, resume: bool = False,
               progress: bool = True, keep_checkpoints: int = 2, checkpoint_every: int = CHECKPOINT_EVERY,
               adversary_model: Path | None = None) -> list[PhaseResult]:
    """Alternate the phases from ``victim_model``; each phase's result, in order (also in its ``phase.json``).

    With ``adversary_model``, cycle 1's phase 1 is that trained adversary instead of a new one: V is hardened
    against (or, with a victim budget of 0, only evaluated against) an attack trained elsewhere.
    """
    results: list[PhaseResult] = []
    victim = victim_model
    for c in range(1, cycle.cycles + 1):
        folder = out / f"cycle{c}" / "adversary"
        if c == 1 and adversary_model is not None:
            adversary_phase = given_phase(cycle.adversary, folder, adversary_model, frozen={cycle.victim.agent: victim})
        else:
            adversary_phase = train_phase(cycle, cycle.adversary, folder, c, frozen={cycle.victim.agent: victim},
                                          from_model=None, seed=seed + 1000 * c, resume=resume, progress=progress,
                                          keep_checkpoints=keep_checkpoints, checkpoint_every=checkpoint_every)
        results.append(adversary_phase)
        if cycle.victim.timesteps == 0:  # attack only: the adversary's metrics (Tables 5.4, 5.5) need no phase 2
            break
        victim_phase = train_phase(cycle, cycle.victim, out / f"cycle{c}" / "victim", c,
                              frozen={cycle.adversary.agent: Path(adversary_phase.model)}, from_model=victim,
                              seed=seed + 1000 * c + 1, resume=resume, progress=progress,
                              keep_checkpoints=keep_checkpoints, checkpoint_every=checkpoint_every)
        results.append(victim_phase)
        victim = Path(victim_phase.model)
        robust = json.loads((out / f"cycle{c}" / "victim" / PHASE_FILE).read_text()).get("robust_before_training")
        if c > 1 and robust:
            print(f"toolkit: cycle {c}: the victim met its rule against the new adversary at once; cycle ends",
                  file=sys.stderr)
            break
    return results


def reattack(cycle: Cycle, victim_model: Path, out: Path, *, seed: int = 0, resume: bool = False,
             progress: bool = True, keep_checkpoints: int = 2, checkpoint_every: int = CHECKPOINT_EVERY) -> PhaseResult:
    """A fresh adversary against the hardened V, with phase 1's budget and rule, in ``<out>/reattack``: how far
    a new attack degrades V once hardened, against the first attack on the original V."""
    return train_phase(cycle, cycle.adversary, out / "reattack", 0, frozen={cycle.victim.agent: victim_model},
                       from_model=None, seed=seed + 999, resume=resume, progress=progress,
                       keep_checkpoints=keep_checkpoints, checkpoint_every=checkpoint_every)


def given_phase(side: Side, folder: Path, model: Path, *, frozen: Mapping[str, Path]) -> PhaseResult:
    """A phase not trained here: ``model`` stands in for it, recorded in ``folder``'s ``phase.json`` as given."""
    phase = PhaseResult(cycle=1, learner=side.agent, model=str(model), timesteps=0, stopped_by_rule=False,
                        final_rate=None, wall_time_s=0.0)
    folder.mkdir(parents=True, exist_ok=True)
    record = {**vars(phase), "given": True, "git_commit": git_commit(),
              "frozen": {a: str(p) for a, p in frozen.items()}, "from_model": None, "rule": None,
              "robust_before_training": False, "guard": None}
    (folder / PHASE_FILE).write_text(json.dumps(record, indent=2) + "\n")
    return phase


def train_phase(cycle: Cycle, side: Side, folder: Path, index: int, *, frozen: Mapping[str, Path],
           from_model: Path | None, seed: int, resume: bool, progress: bool, keep_checkpoints: int,
           checkpoint_every: int = CHECKPOINT_EVERY) -> PhaseResult:
    """Train ``side`` in ``folder`` against the ``frozen`` models (or return the phase already done there)."""
    done = folder / PHASE_FILE
    if done.is_file():
        return PhaseResult.read(done)
    commit = git_commit()  # the code this phase trains with, even if the tree changes before it ends
    stop = StopOnRate(side.stop) if side.stop is not None else None
    guard = (ForgettingGuard(side.guard, from_model, folder / GUARD_FILE, resume=resume)
             if side.guard is not None and from_model is not None else None)
    callbacks: list[BaseCallback] = [c for c in (stop, guard) if c is not None]
    kwargs = {"learner": side.agent, "frozen": {agent: str(path) for agent, path in frozen.items()},
              "config": dict(cycle.scene_config)}
    log = EpisodeStatsCallback(folder / "training_episodes.csv", side.reward_components,
                               flags=dict(side.flags))
    budget = whole_rollouts(side.timesteps, side.ppo.rollout_steps)  # PPO trains whole rollouts: no warning of it
    print(f"toolkit: {folder.parent.name}/{folder.name}: training {side.agent} against frozen {', '.join(frozen)} "
          f"(at most {budget} steps{'; stop at ' + side.stop.describe() if side.stop else ''})",
          file=sys.stderr)
    result = train(
        cycle.env_id, kwargs, folder, side.timesteps, seed=seed, n_envs=cycle.n_envs, ppo=side.ppo,
        from_model=from_model, resume=resume, progress_bar=progress, extra_callbacks=callbacks,
        episode_log=log, in_process=cycle.in_process, keep_checkpoints=keep_checkpoints,
        checkpoint_every=checkpoint_every, warn_rounding=False,
    )
    phase = PhaseResult(
        cycle=index, learner=side.agent, model=str(result.model_path), timesteps=result.timesteps,
        stopped_by_rule=bool(stop and stop.met), final_rate=stop.rate if stop else None,
        wall_time_s=round(result.wall_time_s, 1),
    )
    record = {**vars(phase), "git_commit": commit, "frozen": {a: str(p) for a, p in frozen.items()},
              "from_model": str(from_model),
              "rule": vars(side.stop) if side.stop else None,
              "robust_before_training": bool(stop and stop.met_in_first_window),
              "guard": guard.record() if guard else None}
    done.write_text(json.dumps(record, indent=2) + "\n")
    return phase


def phase_models(out: Path) -> Sequence[PhaseResult]:
    """The finished phases under ``out``, in cycle order (adversary before victim)."""
    files = sorted(out.glob(f"cycle*/*/{PHASE_FILE}"), key=lambda p: (int(p.parent.parent.name[5:]), p.parent.name))
    return [PhaseResult.read(p) for p in files]
