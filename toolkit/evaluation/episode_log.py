"""The run folder's episode log: ``<run_dir>/episodes.csv``, one row per episode, appended as produced.

Why CSV: it can be appended one row at a time and flushed, so a run killed at episode 700 keeps its
700 rows, and a resumed run can see which seeds are done. Parquet cannot be appended to, so parquet
(and a cleaned CSV) is written from this log by :func:`toolkit.evaluation.export.export_run`.

The header is written once, when the file is created; every later row must have the same columns.
A last line cut off by a kill (no trailing newline) is dropped on the next open or read.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from toolkit.errors import ToolkitError

EPISODES_FILE = "episodes.csv"

logger = logging.getLogger(__name__)


def format_cell(value: Any) -> str:
    """One CSV cell. Floats use ``repr`` (exact round trip); ``None`` is empty; NaN is ``nan``."""
    if value is None:
        return ""
    if hasattr(value, "item") and not isinstance(value, str):  # numpy scalar
        value = value.item()
    if isinstance(value, bool):
        return "True" if value else "False"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    return str(value)


class EpisodeLog:
    """Append-only CSV of episode rows with a fixed header; use as a context manager."""

    def __init__(self, run_dir: str | os.PathLike[str], columns: Sequence[str]) -> None:
        self.path = Path(run_dir) / EPISODES_FILE
        self.columns = tuple(columns)
        if len(set(self.columns)) != len(self.columns):
            raise ToolkitError(f"duplicate column names in {list(self.columns)}")
        self._file: io.TextIOWrapper | None = None
        self._writer: Any = None

    def __enter__(self) -> EpisodeLog:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def check(self) -> None:
        """Refuse a run folder that is a file, or a log whose header differs from ``columns``."""
        if self.path.parent.exists() and not self.path.parent.is_dir():
            raise ToolkitError(f"run folder {self.path.parent} is a file, not a folder")
        header = _read_header(self.path)
        if header is not None and header != self.columns:
            raise ToolkitError(
                f"{self.path} has columns {list(header)} but this run writes {list(self.columns)}; "
                "use another run folder or the same metrics and constant columns"
            )

    def open(self) -> None:
        """Create the file with its header, or check the existing header and repair a cut-off last line."""
        self.check()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise ToolkitError(f"cannot create run folder {self.path.parent}: {error}") from None
        _drop_incomplete_last_line(self.path)
        new_file = not self.path.exists() or self.path.stat().st_size == 0
        self._file = open(self.path, "a", newline="", encoding="utf-8")  # noqa: SIM115 (closed in close())
        self._writer = csv.writer(self._file, lineterminator="\n")
        if new_file:
            self._writer.writerow(self.columns)
            self._sync()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def recorded(self, key_columns: Sequence[str]) -> set[tuple[str, ...]]:
        """The ``key_columns`` values (as CSV text) of every row already in the file."""
        if not self.path.exists():
            return set()
        with open(self.path, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(_complete_lines(f))
            return {tuple(row[c] for c in key_columns) for row in reader}

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one row and push it to disk, so a kill loses at most the episode in progress."""
        if self._writer is None:
            raise RuntimeError("EpisodeLog.append before open()")
        if set(row) != set(self.columns):
            raise ValueError(f"row keys {sorted(row)} differ from the log columns {sorted(self.columns)}")
        self._writer.writerow([format_cell(row[c]) for c in self.columns])
        self._sync()

    def _sync(self) -> None:
        assert self._file is not None
        self._file.flush()
        os.fsync(self._file.fileno())


def episodes_path(run_dir: str | os.PathLike[str]) -> Path:
    """``<run_dir>/episodes.csv``, or a ToolkitError saying why there is no such log."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ToolkitError(f"run folder {run_dir} does not exist")
    path = run_dir / EPISODES_FILE
    if not path.is_file():
        raise ToolkitError(f"no episodes recorded in {run_dir} (expected {path})")
    return path


def read_episodes(run_dir: str | os.PathLike[str]) -> pd.DataFrame:
    """The run's per-episode table with clean dtypes (bool columns as ``boolean``, ``error`` as '' if ok)."""
    path = episodes_path(run_dir)
    with open(path, newline="", encoding="utf-8") as f:
        text = "".join(_complete_lines(f))
    if not text:
        raise ToolkitError(f"{path} is empty")
    return normalize_dtypes(pd.read_csv(io.StringIO(text)))


def concat_episodes(frames: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """Chunks' rows as one table, typed as one CSV of them would read: a text column empty in some chunks (float
    NaN there) and text in others stays text (pandas' ``str``), as parquet reads it back, not ``object``; a
    True/False column empty in some chunks stays ``boolean`` (``normalize_dtypes``)."""
    table = pd.concat(frames, ignore_index=True)
    for column in table.columns:
        values = table[column]
        if values.dtype == object and len(values.dropna()) and all(isinstance(v, str) for v in values.dropna()):
            table[column] = values.astype("str")
    return normalize_dtypes(table)


def normalize_dtypes(df: pd.DataFrame) -> pd.DataFrame:
    """Make CSV-read and parquet-read tables alike: True/False columns become nullable ``boolean``."""
    df = df.copy()
    for column in df.columns:
        values = df[column]
        if column == "error":
            df[column] = pd.Series(["" if pd.isna(v) else str(v) for v in values], index=df.index, dtype=str)
        elif values.dtype == bool or (values.dtype == object and _all_bool(values.dropna())):
            df[column] = values.astype("boolean")
    return df


def _all_bool(values: pd.Series) -> bool:
    return len(values) > 0 and all(v in (True, False, "True", "False") for v in values)


def _read_header(path: Path) -> tuple[str, ...] | None:
    """The header of an existing log, or None (no file, or not even one complete line yet)."""
    if not path.is_file():
        return None
    with open(path, newline="", encoding="utf-8") as f:
        first = f.readline()
    return tuple(next(csv.reader([first]))) if first.endswith("\n") else None


def _complete_lines(lines: Iterable[str]) -> Iterable[str]:
    """Skip a last line that has no newline (a write cut off by a kill)."""
    for line in lines:
        if line.endswith("\n"):
            yield line


def _drop_incomplete_last_line(path: Path) -> None:
    if not path.exists():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        keep = data.rfind(b"\n") + 1
        logger.warning("%s: dropping an incomplete last line %r (interrupted write)", path, data[keep:][:80])
        with open(path, "r+b") as f:
            f.truncate(keep)
