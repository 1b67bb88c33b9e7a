"""PNG figures: Table 3.4 metrics per style as bars with CI error bars, and Fig. 3.5-like training curves.

Drawn on a bare ``matplotlib.figure.Figure`` with the Agg canvas: no pyplot global state, no display
needed, safe to call from any process or thread.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from toolkit.errors import ToolkitError
from toolkit.evaluation.thesis import TABLE_3_4, ThesisTable


def plot_metric_bars(
    aggregated: pd.DataFrame,
    path: str | os.PathLike[str],
    *,
    metrics: Sequence[str] | None = None,
    group_column: str = "style",
    level: str | None = None,
    thesis: ThesisTable | None = TABLE_3_4,
) -> Path:
    """One panel per metric, one bar per group with its CI; thesis values as black markers if given.

    ``aggregated`` is :func:`toolkit.evaluation.aggregate.aggregate` output; ``metrics`` defaults to the
    Table 3.4 columns present in it; ``level`` defaults to ``"seeds"`` when present.
    """
    path = _png_path(path)
    for column in (group_column, "metric", "level", "mean", "ci_low", "ci_high"):
        if column not in aggregated.columns:
            raise ToolkitError(f"aggregated table has no column {column!r}; pass aggregate(...) output")
    levels = set(aggregated["level"])
    level = level or ("seeds" if "seeds" in levels else "episodes")
    data = aggregated[aggregated["level"] == level]
    if data.empty:
        raise ToolkitError(f"nothing to plot at level {level!r} (levels: {sorted(levels)})")
    present = list(dict.fromkeys(data["metric"]))
    metrics = (
        list(metrics) if metrics is not None else [m for m in TABLE_3_4.metrics if m in present] or present
    )
    unknown = [m for m in metrics if m not in present]
    if unknown:
        raise ToolkitError(f"metrics {unknown} are not in the aggregated table (has {present})")
    headers = {c.metric: c.header for c in (thesis.columns if thesis else ())}
    groups = list(dict.fromkeys(data[group_column].astype(str)))

    ncols = min(3, len(metrics))
    nrows = math.ceil(len(metrics) / ncols)
    fig = Figure(figsize=(4 * ncols, 3 * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    for index, metric in enumerate(metrics):
        ax = fig.add_subplot(nrows, ncols, index + 1)
        rows = data[data["metric"] == metric]
        rows = rows.set_index(rows[group_column].astype(str)).reindex(groups)
        mean = rows["mean"].to_numpy(float)
        below = np.nan_to_num(mean - rows["ci_low"].to_numpy(float))
        above = np.nan_to_num(rows["ci_high"].to_numpy(float) - mean)
        x = np.arange(len(groups))
        ax.bar(x, mean, yerr=[below, above], capsize=4, color=[f"C{i}" for i in range(len(groups))])
        if thesis is not None:
            published = [(thesis.row(g) or {}).get(metric, np.nan) for g in groups]
            if not np.all(np.isnan(published)):
                ax.plot(x, published, "kD", label=f"thesis Table {thesis.number}")
                if index == 0:
                    ax.legend(fontsize="small")
        ax.set_xticks(x, groups)
        ax.set_title(headers.get(metric, metric), fontsize="medium")
        ax.axhline(0, color="grey", linewidth=0.5)
    over = "training seeds" if level == "seeds" else "episodes"
    fig.suptitle(f"Mean and confidence interval over {over}")
    return _save(fig, path)


def plot_training_curves(
    curves: pd.DataFrame | str | os.PathLike[str],
    path: str | os.PathLike[str],
    *,
    columns: Sequence[str] | None = None,
    x: str = "timesteps",
    group_column: str = "style",
    smooth: int = 1,
) -> Path:
    """One panel per quantity against ``x``, one line per group (thesis Fig. 3.5).

    ``curves`` is a table (or CSV path) in the :mod:`toolkit.evaluation.curves` format; ``columns``
    defaults to every numeric column but ``x``; ``smooth`` is a rolling-mean window in rows. To show
    episode length normalised to [0, 1] as in Fig. 3.5a, divide it by 60 beforehand.
    """
    path = _png_path(path)
    if not isinstance(curves, pd.DataFrame):
        if not Path(curves).is_file():
            raise ToolkitError(f"no such training-curve CSV: {curves}")
        curves = pd.read_csv(curves)
    if smooth < 1:
        raise ToolkitError(f"smooth must be >= 1, got {smooth}")
    for column in (x, group_column):
        if column not in curves.columns:
            raise ToolkitError(f"training curves have no column {column!r} (have {list(curves.columns)})")
    if columns is None:
        columns = [c for c in curves.select_dtypes("number").columns if c not in (x, group_column)]
    missing = [c for c in columns if c not in curves.columns]
    if missing or not columns:
        raise ToolkitError(
            f"training curves lack columns {missing or 'to plot'} (have {list(curves.columns)})"
        )

    ncols = min(2, len(columns))
    nrows = math.ceil(len(columns) / ncols)
    fig = Figure(figsize=(5 * ncols, 3 * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(nrows, ncols, i + 1) for i in range(len(columns))]
    for group, rows in curves.groupby(group_column, sort=False):
        rows = rows.sort_values(x)
        for ax, column in zip(axes, columns, strict=True):
            values = rows[column].astype(float).rolling(smooth, min_periods=1).mean()
            ax.plot(rows[x], values, label=str(group))
    for ax, column in zip(axes, columns, strict=True):
        ax.set_title(column, fontsize="medium")
        ax.set_xlabel(x)
        ax.legend(fontsize="small")
    return _save(fig, path)


def _png_path(path: str | os.PathLike[str]) -> Path:
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ToolkitError(f"plots are written as PNG; {path} should end in .png")
    return path


def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path
