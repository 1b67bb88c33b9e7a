"""Training-curve tables (thesis Figs. 3.4/3.5) from SB3 monitor files, TensorBoard logs or a plain CSV, and
the training episode logs the toolkit's trainer writes (:func:`read_training_log`).

One simple long format for all sources, which :func:`toolkit.evaluation.plots.plot_training_curves`
draws: one row per logged point, a ``timesteps`` column, one column per quantity (``episode_length``,
``reward``, ``reward_high_speed``, ...) and constant columns such as ``style``. A hand-written CSV in
that shape works as is (``pd.read_csv``), e.g.::

    style,timesteps,episode_length,reward_high_speed,reward_right_lane,reward_collision
    standard,60,60,4.1,1.2,0
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import pandas as pd

from toolkit.errors import ToolkitError

TRAINING_LOG_CSV = "training_episodes.csv"  # written while training (one row per episode, appended)
TRAINING_LOG_PARQUET = "training_episodes.parquet"  # the same table after ``toolkit compact``


def load_monitor_csv(path: str | os.PathLike[str], **constants: str | int | float) -> pd.DataFrame:
    """An SB3 ``Monitor`` file (``#{json}`` line, then ``r,l,t[,info keys]``) as a training-curve table.

    ``timesteps`` is the cumulative sum of ``l`` (env steps at each episode's end), ``episode_length``
    is ``l`` (steps; at 1 decision per second that is seconds), ``reward`` is ``r``; info keywords
    logged by the Monitor (e.g. reward components) are kept as columns.
    """
    path = Path(path)
    if not path.is_file():
        raise ToolkitError(f"no such monitor file: {path}")
    with open(path, encoding="utf-8") as f:
        first = f.readline()
    if not first.startswith("#"):
        raise ToolkitError(f"{path} is not an SB3 monitor file (its first line should be #{{json}})")
    try:
        json.loads(first[1:])
    except json.JSONDecodeError as error:
        raise ToolkitError(f"{path}: bad monitor header line: {error}") from None
    raw = pd.read_csv(path, skiprows=1)
    if not {"r", "l"} <= set(raw.columns):
        raise ToolkitError(f"{path} lacks the monitor columns r and l (has {list(raw.columns)})")
    curves = raw.drop(columns=["r", "l", "t"], errors="ignore")
    curves.insert(0, "reward", raw["r"].astype(float))
    curves.insert(0, "episode_length", raw["l"].astype(float))
    curves.insert(0, "timesteps", raw["l"].cumsum().astype(int))
    return _with_constants(curves, constants)


def training_log_file(path: str | os.PathLike[str]) -> Path | None:
    """A seed's training episode log: ``path`` is its seed folder or its ``training_episodes.csv``.

    The compacted ``.parquet`` beside the CSV wins; None if there is neither.
    """
    path = Path(path)
    csv = path / TRAINING_LOG_CSV if path.is_dir() else path
    if csv.suffix != ".csv":
        return None
    for candidate in (csv.with_suffix(".parquet"), csv):
        if candidate.is_file():
            return candidate
    return None


def read_training_log(path: str | os.PathLike[str]) -> pd.DataFrame:
    """The table of :func:`training_log_file` (``pd.read_csv`` of the CSV, or the parquet written from it)."""
    log = training_log_file(path)
    if log is None:
        raise ToolkitError(f"no training log ({TRAINING_LOG_CSV} or {TRAINING_LOG_PARQUET}) at {path}")
    return pd.read_parquet(log) if log.suffix == ".parquet" else pd.read_csv(log)


def load_tensorboard_scalars(
    logdir: str | os.PathLike[str],
    tags: Mapping[str, str] | Sequence[str] = ("rollout/ep_len_mean", "rollout/ep_rew_mean"),
    **constants: str | int | float,
) -> pd.DataFrame:
    """TensorBoard scalars (e.g. SB3's ``rollout/ep_len_mean``) joined on their step as ``timesteps``.

    ``tags`` maps tag -> column name, or lists tags (the column is the part after the last '/').
    """
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    logdir = Path(logdir)
    if not logdir.exists():
        raise ToolkitError(f"no such TensorBoard log: {logdir}")
    names = dict(tags) if isinstance(tags, Mapping) else {t: t.rsplit("/", 1)[-1] for t in tags}
    accumulator = EventAccumulator(str(logdir), size_guidance={"scalars": 0})
    accumulator.Reload()
    available = accumulator.Tags().get("scalars", [])
    missing = [t for t in names if t not in available]
    if missing:
        raise ToolkitError(f"{logdir} has no scalars {missing}; it has {sorted(available)}")
    curves: pd.DataFrame | None = None
    for tag, column in names.items():
        series = pd.DataFrame(
            [(e.step, e.value) for e in accumulator.Scalars(tag)], columns=["timesteps", column]
        ).drop_duplicates("timesteps", keep="last")
        curves = series if curves is None else curves.merge(series, on="timesteps", how="outer")
    assert curves is not None
    return _with_constants(curves.sort_values("timesteps", ignore_index=True), constants)


def _with_constants(curves: pd.DataFrame, constants: Mapping[str, str | int | float]) -> pd.DataFrame:
    for position, (name, value) in enumerate(constants.items()):
        curves.insert(position, name, value)
    return curves
