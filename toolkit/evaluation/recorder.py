"""Run a policy for N seeded episodes and record one row per episode, resumably.

Episode ``i`` uses seed ``base_seed + i``. With a ``run_dir`` every row is appended to
``<run_dir>/episodes.csv`` as soon as the episode ends; a rerun with the same arguments skips the
(constant columns, seed) pairs already in the file, so after any number of interruptions each seed
appears exactly once. Several evaluations (e.g. one per style) may share a run folder if they differ
in a constant column.

Simulator errors: an exception from ``env.reset`` or ``env.step`` ends that episode only. It is logged
with its seed and recorded as a row whose ``error`` column holds ``"<ExceptionType>: <message>"`` and
whose metric columns are empty. That row counts as recorded (a resume does not retry it: the seeded
simulator would fail again) and aggregation leaves it out. An env built by a factory is closed and
rebuilt after an error; an env passed in is reused (reset) as is. Exceptions from the policy or the
metrics are bugs, not simulator errors, and stop the run (as do KeyboardInterrupt and a ToolkitError
from the env, i.e. a bad configuration that would fail every episode).
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from toolkit.errors import ToolkitError
from toolkit.evaluation.episode_log import EpisodeLog, format_cell
from toolkit.evaluation.metrics import EpisodeMetrics, Scalar
from toolkit.evaluation.policies import Policy

logger = logging.getLogger(__name__)

RECORDER_COLUMNS: tuple[str, ...] = ("episode", "seed", "steps")
"""Added to every row: episode index (seed - base_seed), env seed, env steps taken."""
ERROR_COLUMN = "error"
"""Last column of every row: '' for a complete episode, else the simulator error."""

EnvSource = gym.Env | Callable[[], gym.Env]
RecordedRow = dict[str, Scalar | None]
"""A recorded episode; a failed episode's metric values are None (empty in the CSV, NaN when read)."""


def record_episodes(
    env: EnvSource,
    policy: Policy,
    metrics: EpisodeMetrics,
    n_episodes: int,
    *,
    base_seed: int = 0,
    run_dir: str | os.PathLike[str] | None = None,
    constants: Mapping[str, Scalar] | None = None,
    max_steps: int | None = None,
    resume_key: Sequence[str] | None = None,
    first_episode: int = 0,
) -> Iterator[RecordedRow]:
    """Yield one row per newly recorded episode (seeds ``base_seed .. base_seed + n_episodes - 1``).

    ``env`` is a built gymnasium env (caller closes it) or a zero-argument factory (the recorder builds,
    rebuilds after a simulator error, and closes it). ``constants`` are columns copied into every row
    (e.g. ``style``, ``model_id``, ``training_seed``) and, with the seed, identify an episode on resume;
    ``resume_key`` names the constants that do (default: all), so a column such as a file path that may
    change between runs of the same episodes can be recorded without making them look new.
    A log with other columns is refused, unless it already holds every requested episode (nothing to add).
    ``first_episode`` numbers the episodes from there (a chunk of a longer evaluation: its episode i is
    seed ``base_seed + i - first_episode``, so numbers are global across chunks). ``max_steps`` caps an
    episode's length for envs without a time limit. Nothing runs until the
    iterator is consumed, e.g. ``rows = list(record_episodes(...))``; the arguments are checked at once.
    Rows have the columns ``(*constants, "episode", "seed", "steps", *metrics.columns, "error")``.
    """
    constants = {name: _plain(value) for name, value in (constants or {}).items()}
    _check_int("n_episodes", n_episodes, minimum=0)
    _check_int("base_seed", base_seed, minimum=0)
    _check_int("first_episode", first_episode, minimum=0)
    if max_steps is not None:
        _check_int("max_steps", max_steps, minimum=1)
    if not (isinstance(env, gym.Env) or callable(env)):
        raise ToolkitError(
            f"env must be a gymnasium Env or a factory returning one, not {type(env).__name__}"
        )
    if not callable(policy):
        raise ToolkitError(f"policy must be a callable obs -> action, not {type(policy).__name__}")
    reserved = {*RECORDER_COLUMNS, *metrics.columns, ERROR_COLUMN}
    clashes = sorted(reserved & set(constants))
    if clashes:
        raise ToolkitError(f"constant columns {clashes} clash with recorder/metric columns")
    for name, value in constants.items():
        if not isinstance(value, (str, int, float, bool)):
            raise ToolkitError(
                f"constant column {name!r} must be a str/int/float/bool, not {type(value).__name__}"
            )
    key = constants if resume_key is None else {name: constants[name] for name in resume_key if name in constants}
    if resume_key is not None and len(key) != len(resume_key):
        raise ToolkitError(f"resume_key {sorted(set(resume_key) - set(constants))} are not constant columns")
    columns = (*constants, *RECORDER_COLUMNS, *metrics.columns, ERROR_COLUMN)
    log = EpisodeLog(run_dir, columns) if run_dir is not None else None
    seeds = range(base_seed, base_seed + n_episodes)
    todo = _pending(log, key, seeds) if log is not None else list(seeds)
    if log is not None and todo:
        log.check()
    return _record(env, policy, metrics, seeds, todo, base_seed - first_episode, log, constants, max_steps)


def _record(
    env_source: EnvSource,
    policy: Policy,
    metrics: EpisodeMetrics,
    seeds: range,
    todo: list[int],
    seed_of_episode_0: int,
    log: EpisodeLog | None,
    constants: dict[str, Scalar],
    max_steps: int | None,
) -> Iterator[RecordedRow]:
    factory = None if isinstance(env_source, gym.Env) else env_source
    env: gym.Env | None = env_source if factory is None else None
    if log is not None and not todo:
        return  # all recorded: the log is left as it is, even one written with other columns by older code
    with log if log is not None else contextlib.nullcontext():
        if len(todo) < len(seeds):
            logger.info(
                "%s: %d of %d episodes already recorded, recording the other %d",
                log.path if log else "",
                len(seeds) - len(todo),
                len(seeds),
                len(todo),
            )
        try:
            for seed in todo:
                if env is None:
                    assert factory is not None
                    env = factory()
                row = _play_episode(env, policy, metrics, seed, max_steps)
                row = {**constants, "episode": seed - seed_of_episode_0, **row}
                if row[ERROR_COLUMN]:
                    logger.error("episode %d (seed %d) failed: %s", row["episode"], seed, row[ERROR_COLUMN])
                    if factory is not None:
                        _close_quietly(env)
                        env = None
                if log is not None:
                    log.append(row)
                yield row
        finally:
            if factory is not None and env is not None:
                _close_quietly(env)


def _pending(log: EpisodeLog, constants: dict[str, Scalar], seeds: range) -> list[int]:
    """The seeds of ``seeds`` not yet in ``log`` for these constants (all of them if the log cannot say)."""
    try:
        done = log.recorded((*constants, "seed"))
    except KeyError:  # a log with other columns: check() refuses it
        return list(seeds)
    constant_key = tuple(format_cell(v) for v in constants.values())
    return [seed for seed in seeds if (*constant_key, str(seed)) not in done]


def _play_episode(
    env: gym.Env, policy: Policy, metrics: EpisodeMetrics, seed: int, max_steps: int | None
) -> RecordedRow:
    reset_policy = getattr(policy, "reset", None)
    if callable(reset_policy):
        reset_policy(seed)
    observe = getattr(policy, "observe", None)
    steps = 0
    try:
        obs, _info = env.reset(seed=seed)
    except ToolkitError:
        raise
    except Exception as error:
        return _failed_row(metrics, seed, steps, error)
    metrics.reset()
    while max_steps is None or steps < max_steps:
        action = policy(obs)
        try:
            obs, reward, terminated, truncated, info = env.step(action)
        except ToolkitError:
            raise
        except Exception as error:
            return _failed_row(metrics, seed, steps, error)
        steps += 1
        metrics.update(info, float(reward))
        if callable(observe):
            observe(info)
        if terminated or truncated:
            break
    return {"seed": seed, "steps": steps, **metrics.finish(), ERROR_COLUMN: ""}


def _failed_row(metrics: EpisodeMetrics, seed: int, steps: int, error: Exception) -> RecordedRow:
    logger.debug("seed %d traceback", seed, exc_info=error)
    message = " ".join(f"{type(error).__name__}: {error}".split())[:500]
    empty: dict[str, Any] = dict.fromkeys(metrics.columns)
    return {"seed": seed, "steps": steps, **empty, ERROR_COLUMN: message}


def _close_quietly(env: gym.Env) -> None:
    try:
        env.close()
    except Exception as error:  # a crashed simulator may fail to close; the run goes on
        logger.warning("closing the env after an error failed: %s", error)


def _plain(value: Any) -> Any:
    """numpy scalars (e.g. a seed from ``np.arange``) as Python scalars."""
    return value.item() if isinstance(value, np.generic) else value


def _check_int(name: str, value: object, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ToolkitError(f"{name} must be an integer >= {minimum}, got {value!r}")
