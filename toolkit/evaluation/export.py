"""Export a run folder's episode table (the streaming ``episodes.csv`` log) to CSV or parquet.

The export is a clean copy of the log: cut-off last lines dropped, bool columns typed, ``error`` ''
for complete episodes. It goes to ``<run_dir>/export/episodes.<fmt>`` unless ``out`` is given.
"""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd

from toolkit.errors import ToolkitError
from toolkit.evaluation.episode_log import normalize_dtypes, read_episodes

EXPORT_FORMATS: tuple[str, ...] = ("csv", "parquet")


def export_run(
    run_dir: str | os.PathLike[str], fmt: str = "csv", out: str | os.PathLike[str] | None = None
) -> Path:
    """Write the run's per-episode table as ``fmt`` and return the written path."""
    fmt = _check_format(fmt)
    episodes = read_episodes(run_dir)
    path = Path(out) if out is not None else Path(run_dir) / "export" / f"episodes.{fmt}"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    if fmt == "csv":
        episodes.to_csv(tmp, index=False)
    else:
        episodes.to_parquet(tmp, index=False)
    tmp.replace(path)  # never leave a half-written export behind
    return path


def read_table(path: str | os.PathLike[str]) -> pd.DataFrame:
    """Read an exported ``.csv`` or ``.parquet`` back with the same dtypes as :func:`read_episodes`."""
    path = Path(path)
    if not path.is_file():
        raise ToolkitError(f"no such table: {path}")
    fmt = _check_format(path.suffix.lstrip("."))
    return normalize_dtypes(pd.read_csv(path) if fmt == "csv" else pd.read_parquet(path))


def _check_format(fmt: str) -> str:
    normalized = str(fmt).strip().lower()
    if normalized not in EXPORT_FORMATS:
        raise ToolkitError(f"unknown export format {fmt!r}; choose one of {', '.join(EXPORT_FORMATS)}")
    return normalized
