"""Markdown tables: our aggregated numbers beside the thesis's, e.g. ``30.6 ± 0.3 (thesis 30.6)``."""

from __future__ import annotations

import math

import pandas as pd

from toolkit.errors import ToolkitError
from toolkit.evaluation.thesis import TABLE_3_4, ThesisTable


def render_comparison(
    aggregated: pd.DataFrame,
    table: ThesisTable = TABLE_3_4,
    *,
    row_column: str = "style",
    level: str | None = None,
    episodes: tuple[int, int] | None = None,
) -> str:
    """A markdown table with the thesis's rows and columns; each cell ``ours (thesis x)``.

    ``aggregated`` is :func:`toolkit.evaluation.aggregate.aggregate` (or ``totals``) output. ``level``
    picks ``"seeds"`` or ``"episodes"``; by default ``"seeds"`` when present. Thesis rows come first, in
    the thesis's order (matched case-insensitively), then our rows the thesis lacks. Symmetric t
    intervals print as ``mean ± half-width``, asymmetric Wilson intervals as ``mean [low, high]``.
    ``episodes`` = (episodes per seed, seeds) puts our real episode count in the caption (the thesis's
    caption gives its own).
    """
    for column in (row_column, "metric", "level", "mean", "ci_low", "ci_high"):
        if column not in aggregated.columns:
            raise ToolkitError(f"aggregated table has no column {column!r}; pass aggregate(...) output")
    levels = set(aggregated["level"])
    level = level or ("seeds" if "seeds" in levels else "episodes")
    if level not in levels:
        raise ToolkitError(f"level {level!r} not in the aggregated table (has {sorted(levels)})")
    ours = aggregated[aggregated["level"] == level].copy()
    ours["_row"] = ours[row_column].astype(str).str.lower()
    if ours.duplicated(["_row", "metric"]).any():
        raise ToolkitError(
            f"several aggregated rows per {row_column!r} and metric; filter to one table first"
        )
    cells = {(r["_row"], r["metric"]): r for _, r in ours.iterrows()}
    labels = dict(zip(ours["_row"], ours[row_column].astype(str), strict=False))

    thesis_keys = {label.lower(): label for label in table.rows}
    row_keys = list(thesis_keys) + [k for k in dict.fromkeys(ours["_row"]) if k not in thesis_keys]
    header = [table.row_header, *(c.header for c in table.columns)]
    lines = [
        f"Table {table.number} (thesis): {table.caption} Ours: {_count(episodes)}95% CI, level = {level}.",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "|".join(["---"] * len(header)) + "|",
    ]
    for key in row_keys:
        cells_of_row = [thesis_keys.get(key) or labels[key]]
        for column in table.columns:
            ours_cell = cells.get((key, column.metric))
            text = "—" if ours_cell is None else format_estimate(ours_cell, column.decimals)
            thesis_value = (table.row(key) or {}).get(column.metric)
            if thesis_value is not None:
                text += f" (thesis {thesis_value:g})"
            cells_of_row.append(text)
        lines.append("| " + " | ".join(cells_of_row) + " |")
    return "\n".join(lines) + "\n"


def format_estimate(estimate: pd.Series, decimals: int) -> str:
    """``mean ± half`` for a symmetric interval, ``mean [low, high]`` otherwise, ``mean`` without one."""
    mean, low, high = float(estimate["mean"]), float(estimate["ci_low"]), float(estimate["ci_high"])
    if math.isnan(mean):
        return "—"
    if math.isnan(low) or math.isnan(high):
        return f"{mean:.{decimals}f}"
    half = (high - low) / 2
    if math.isclose(mean - low, high - mean, rel_tol=1e-6, abs_tol=1e-12):
        return f"{mean:.{decimals}f} ± {half:.{decimals}f}"
    return f"{mean:.{decimals}f} [{low:.{decimals}f}, {high:.{decimals}f}]"


def _count(episodes: tuple[int, int] | None) -> str:
    if episodes is None:
        return ""
    per_seed, seeds = episodes
    return f"{per_seed} episodes per seed × {seeds} seed{'s' if seeds != 1 else ''}, "
