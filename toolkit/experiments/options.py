"""The options every experiment's run shares, checked in one place, and the evaluation constants they use.

Each experiment's run (``HighwayRun``, ``ParkingRun``, ``AdversarialHighwayRun``, ``AdversarialParkingRun``) is a
frozen dataclass deriving from ``RunOptions`` (the highway and parking ones through ``AgentOptions``), as SB3's
algorithms share their base class's arguments: one definition of the seeds, evaluation, run-folder and execution
options, and of their checks, while call sites keep reading ``run.seeds``. Every field is a CLI option of the same
name; an experiment's own default (``n_envs``, ``eval_episodes``, ``ppo``) is a redeclared field.

Light imports only (``PPOConfig``, which loads SB3, for type checking): ``toolkit plan`` imports the constants
while building its parser.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from toolkit.errors import ToolkitError
from toolkit.training.trainer import CHECKPOINT_EVERY

if TYPE_CHECKING:  # SB3 loads with it: the subclasses import it for their defaults
    from toolkit.training.config import PPOConfig

EVAL_CHUNK = 100  # episodes per evaluation chunk: fixed seed ranges, so a resume never repeats one
EVAL_BASE_SEED = 1_000_000  # the standard evaluation episodes' first seed; training seeds never reach it
EVAL_EPISODES = 1000  # Tables 3.4/3.5, 4.13 and 5.1: 1,000 test episodes per agent


def check_seeds(seeds: Sequence[int], option: str = "--seed") -> None:
    """Training seeds: at least one, none negative (the evaluation's own seeds are), none twice (one agent each)."""
    if not seeds or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise ToolkitError(f"{option} needs distinct non-negative integers, got {list(seeds)}")


@dataclass(frozen=True, kw_only=True)
class RunOptions:
    """What every experiment's run takes besides its own settings: seeds, evaluation, run folder, execution.

    Keyword-only, so an experiment adds required fields (a victim) after these defaults. ``__post_init__``
    refuses impossible values with the CLI option's name, before any work.
    """

    seeds: tuple[int, ...] = (0,)
    n_envs: int  # each experiment's own default: how many envs (or cores) its training uses
    eval_episodes: int = EVAL_EPISODES
    eval_seed: int = EVAL_BASE_SEED  # the evaluation's first episode seed (its own folder unless the default)
    out: Path | None = None  # the run folder (None: the experiment's default under runs/)
    resume: bool = False
    force: bool = False  # discard what the run folder holds when its settings differ (--force)
    progress: bool = True
    ray: bool = False  # seeds and evaluation chunks as Ray tasks (toolkit.parallel)
    keep_checkpoints: int = 2  # the last K checkpoints kept (and the best)
    checkpoint_every: int = CHECKPOINT_EVERY  # steps between checkpoints, rounded up to whole rollouts

    def __post_init__(self) -> None:
        """One check per option, in a fixed order: with several bad, the first names the error."""
        if self.keep_checkpoints < 1:
            raise ToolkitError(f"--keep-checkpoints must be at least 1, got {self.keep_checkpoints}")
        if self.checkpoint_every < 1:
            raise ToolkitError(f"--checkpoint-every must be at least 1 step, got {self.checkpoint_every}")
        if self.eval_seed < 0:
            raise ToolkitError(f"--eval-seed must be >= 0, got {self.eval_seed}")
        if self._checked_timesteps is not None and self._checked_timesteps <= 0:
            raise ToolkitError(f"--timesteps must be positive, got {self._checked_timesteps}")
        if self.n_envs < 1:
            raise ToolkitError(f"--n-envs must be at least 1, got {self.n_envs}")
        if self.eval_episodes < 0:
            raise ToolkitError(f"--eval-episodes must be >= 0, got {self.eval_episodes}")
        check_seeds(self.seeds)

    @property
    def _checked_timesteps(self) -> int | None:
        """The training budget checked as ``--timesteps`` among the other options (None: nothing to check)."""
        return None


@dataclass(frozen=True, kw_only=True)
class AgentOptions(RunOptions):
    """The single-agent experiments' options (``toolkit highway``, ``toolkit parking``): one agent per seed,
    trained from scratch, fine-tuned (``from_model``) or loaded (``model``), then evaluated."""

    timesteps: int | None = None  # None: the experiment's default budget (from scratch or fine-tuning)
    model: Path | None = None  # evaluate this trained model ('{seed}': one per seed) instead of training
    from_model: Path | None = None  # fine-tune this model ('{seed}': one per seed)
    deterministic: bool = True  # evaluate the policy's most likely action
    env_overrides: dict[str, Any] = field(default_factory=dict)
    ppo: PPOConfig  # each experiment's own default

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.model is not None and self.from_model is not None:
            raise ToolkitError("--model (evaluate a trained model) and --from-model (fine-tune) exclude each other")
        if self.model is not None and self.eval_episodes == 0:  # 0 means "train only": here nothing is trained
            raise ToolkitError("--eval-episodes 0 with --model would neither train nor evaluate: give the number of "
                               "evaluation episodes")

    @property
    def _checked_timesteps(self) -> int | None:
        return self.timesteps

