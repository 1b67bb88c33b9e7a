"""Aggregate per-episode rows into the thesis tables: a mean and a 95% CI per metric and group.

The result is a long ("tidy") table, one row per (group, metric, level), with the columns
``(*by, "metric", "level", "mean", "ci_low", "ci_high", "n", "method")``:

- ``level="episodes"``: all episodes of the group pooled (n = episodes with a value).
- ``level="seeds"`` (only with ``seed_column``, e.g. ``training_seed``): the mean of the per-seed means
  with an interval over seeds (n = seeds). This is the honest uncertainty of a training recipe; the
  pooled interval only says how well 1000 episodes pin down each trained model.

Numeric columns are averaged (NaNs, e.g. ``avg_decel_mps2`` of an episode without braking, are left
out), with a t interval cut to the values the column can take (``METRIC_BOUNDS``, and ``bounds``: a count is
never negative, a 60 s episode never longer); bool columns become a rate in percent named ``<column>_pct``
(``collided`` -> ``collided_pct``), with a Wilson interval (over seeds: at the seeds' effective number of
episodes). ``method`` names the interval: ``t``, ``t, clipped to [0, 60]`` where the cut acted, ``wilson``,
``wilson, seed-clustered``. Failed episodes (non-empty ``error``) are left out, with a warning.
See :mod:`toolkit.evaluation.stats` for why t and Wilson.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator, Mapping, Sequence

import pandas as pd
from pandas.api.types import is_bool_dtype, is_numeric_dtype

from toolkit.errors import ToolkitError
from toolkit.evaluation.metrics import METRIC_BOUNDS
from toolkit.evaluation.stats import Interval, clip_interval, seed_wilson_interval, t_interval, wilson_interval

logger = logging.getLogger(__name__)

BOOKKEEPING_COLUMNS: tuple[str, ...] = ("episode", "seed", "steps")
AGGREGATE_COLUMNS: tuple[str, ...] = ("metric", "level", "mean", "ci_low", "ci_high", "n", "method")


def aggregate(
    episodes: pd.DataFrame,
    by: Sequence[str] = ("style",),
    *,
    metrics: Sequence[str] | None = None,
    seed_column: str | None = None,
    confidence: float = 0.95,
    bounds: Mapping[str, tuple[float, float]] | None = None,
) -> pd.DataFrame:
    """Mean and CI of each metric per group; see the module docstring for the returned columns.

    ``metrics`` defaults to every numeric or bool column except ``by``, ``seed_column`` and the
    bookkeeping columns (episode, seed, steps). Groups keep their order of first appearance. ``bounds``
    adds to (or overrides) ``METRIC_BOUNDS``, e.g. the run's episode cap (``metrics.episode_bounds``).
    """
    by = list(by)
    if not 0 < confidence < 1:
        raise ToolkitError(f"confidence must be between 0 and 1, got {confidence}")
    episodes = _complete_episodes(episodes, [*by, *([seed_column] if seed_column else [])])
    metrics = list(metrics) if metrics is not None else _default_metrics(episodes, [*by, seed_column])
    for metric in metrics:
        if metric not in episodes.columns:
            raise ToolkitError(f"unknown metric column {metric!r}; columns are {list(episodes.columns)}")
        if not (is_numeric_dtype(episodes[metric]) or is_bool_dtype(episodes[metric])):
            raise ToolkitError(f"metric column {metric!r} is not numeric or bool ({episodes[metric].dtype})")

    limits = {**METRIC_BOUNDS, **(bounds or {})}
    rows = []
    for key, group in _groups(episodes, by):
        for metric in metrics:
            rate = is_bool_dtype(group[metric])
            name = f"{metric}_pct" if rate else metric
            rows.append((*key, name, "episodes", *_pooled(group[metric], rate, confidence, limits.get(metric))))
            if seed_column is not None:
                rows.append((*key, name, "seeds", *_over_seeds(group, metric, seed_column, rate, confidence,
                                                               limits.get(metric))))
    return pd.DataFrame(rows, columns=[*by, *AGGREGATE_COLUMNS])


def totals(
    episodes: pd.DataFrame,
    by: Sequence[str] = ("style",),
    columns: Sequence[str] = ("collided", "km_travelled"),
) -> pd.DataFrame:
    """Sums per group (Table 3.1 counts collisions and km over a test run), in :func:`aggregate`'s format.

    Metrics are named ``<column>_total``; ``ci_low``/``ci_high`` are NaN and ``n`` is the episode count.
    """
    by = list(by)
    episodes = _complete_episodes(episodes, [*by, *columns])
    rows = []
    for key, group in _groups(episodes, by):
        for column in columns:
            values = group[column].dropna()
            total = float(values.astype(float).sum())
            rows.append(
                (*key, f"{column}_total", "episodes", total, float("nan"), float("nan"), len(values), "sum")
            )
    return pd.DataFrame(rows, columns=[*by, *AGGREGATE_COLUMNS])


def claim_values(episodes: pd.DataFrame, column: str, seed_column: str = "training_seed") -> pd.Series:
    """What a claim about ``column`` is tested over: its mean per training seed (a bool column as a rate in %), or,
    where the episodes come from one seed, the episodes' own values (one evaluation: its episodes are the sample)."""
    values = episodes[column].astype(float) * (100.0 if is_bool_dtype(episodes[column]) else 1.0)
    if seed_column not in episodes.columns or episodes[seed_column].nunique() < 2:  # a planner run has no seeds
        return values.dropna().reset_index(drop=True)
    return values.groupby(episodes[seed_column]).mean()


def _complete_episodes(episodes: pd.DataFrame, required: Sequence[str]) -> pd.DataFrame:
    if not isinstance(episodes, pd.DataFrame):
        raise ToolkitError(f"expected a DataFrame of episodes, got {type(episodes).__name__}")
    missing = [c for c in required if c not in episodes.columns]
    if missing:
        raise ToolkitError(f"episode table has no column(s) {missing}; columns are {list(episodes.columns)}")
    if "error" in episodes.columns:
        failed = episodes["error"].fillna("").astype(str) != ""
        if failed.any():
            logger.warning("leaving out %d failed episode(s) of %d", int(failed.sum()), len(episodes))
            episodes = episodes[~failed]
    if episodes.empty:
        raise ToolkitError("no complete episodes to aggregate")
    return episodes


def _default_metrics(episodes: pd.DataFrame, exclude: Sequence[str | None]) -> list[str]:
    skip = {*BOOKKEEPING_COLUMNS, *(c for c in exclude if c)}
    return [
        c
        for c in episodes.columns
        if c not in skip and (is_numeric_dtype(episodes[c]) or is_bool_dtype(episodes[c]))
    ]


def _groups(episodes: pd.DataFrame, by: list[str]) -> Iterator[tuple[tuple, pd.DataFrame]]:
    if not by:
        yield (), episodes
        return
    for key, group in episodes.groupby(by, sort=False, dropna=False):
        yield (key if isinstance(key, tuple) else (key,)), group


Estimate = tuple[float, float, float, int, str]  # mean, ci_low, ci_high, n, method


def _pooled(values: pd.Series, rate: bool, confidence: float, limits: tuple[float, float] | None) -> Estimate:
    """All episodes of a group: a t interval inside ``limits``, or for a rate a Wilson interval, in percent."""
    if rate:
        values = values.dropna().astype(bool)
        ci = wilson_interval(int(values.sum()), len(values), confidence)
        return ci.mean * 100, ci.low * 100, ci.high * 100, ci.n, "wilson"
    return _bounded_t(t_interval(values, confidence), limits)


def _over_seeds(group: pd.DataFrame, metric: str, seed_column: str, rate: bool, confidence: float,
                limits: tuple[float, float] | None) -> Estimate:
    """Mean of the per-seed means with a t interval over seeds inside ``limits``; for a rate Wilson's at the seeds'
    effective number of episodes (``stats.seed_wilson_interval``), in percent."""
    per_seed = group.groupby(seed_column, sort=False)[metric].agg(
        lambda v: v.dropna().astype(float).mean())
    if rate:
        counts = group.groupby(seed_column, sort=False)[metric].count()
        ci = seed_wilson_interval(per_seed, counts[per_seed.index], confidence)
        mean = float((per_seed * 100).mean())  # the mean of the per-seed percentages, as the other metrics'
        return mean, ci.low * 100, ci.high * 100, ci.n, "wilson, seed-clustered"
    return _bounded_t(t_interval(per_seed, confidence), limits)


def _bounded_t(ci: Interval, limits: tuple[float, float] | None) -> Estimate:
    """A t interval cut to ``limits``; its method says where the cut acted."""
    if limits is None or not (ci.low < limits[0] or ci.high > limits[1]):  # NaN bounds (one seed): nothing to cut
        return ci.mean, ci.low, ci.high, ci.n, "t"
    cut = clip_interval(ci, *limits)
    return cut.mean, cut.low, cut.high, cut.n, f"t, clipped to {_range_text(*limits)}"


def _range_text(low: float, high: float) -> str:
    if math.isinf(high):
        return f"≥ {low:g}"
    if math.isinf(low):
        return f"≤ {high:g}"
    return f"[{low:g}, {high:g}]"
