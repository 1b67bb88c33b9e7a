"""The demonstrations file: one parquet row per decision of an expert's episode, written as episodes end.

``toolkit demos`` (``toolkit.experiments.demos``) writes it, behaviour cloning (``toolkit.training.imitation``)
reads it. A row: ``episode`` (index in the recording), ``seed`` (the episode's reset seed), ``step``, ``obs`` (the
observation the decision was taken on), ``action`` (the expert's clean action: the label), ``executed`` (what was
stepped: the label plus the recording's noise, clipped), ``reward``, ``terminated``, ``truncated``, and the
episode's outcome on each of its rows (``is_success``, ``termination_reason``). Vectors are fixed-size lists of
float32, the env's own dtype, so they read back bit for bit; the reward is the env's float64.

The recording's settings (env, noise, seeds, command) are JSON in the file's key-value metadata under
``toolkit.demos``, so the file alone says what it was recorded for. Row groups are written per batch of whole
episodes and the footer when the writer closes (also on Ctrl-C): an interrupted file holds its finished episodes.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from toolkit.errors import ToolkitError

METADATA_KEY = b"toolkit.demos"
FORMAT_VERSION = 1
VECTOR_COLUMNS = ("obs", "action", "executed")
SCALAR_TYPES: dict[str, pa.DataType] = {
    "episode": pa.int32(), "seed": pa.int64(), "step": pa.int32(), "reward": pa.float64(),
    "terminated": pa.bool_(), "truncated": pa.bool_(), "is_success": pa.bool_(), "termination_reason": pa.string(),
}
COLUMNS = ("episode", "seed", "step", *VECTOR_COLUMNS, "reward", "terminated", "truncated", "is_success",
           "termination_reason")


@dataclass(frozen=True)
class Demos:
    """A demonstrations file's rows as arrays (one entry per decision; vectors as (pairs, size)) and settings."""

    episode: np.ndarray
    seed: np.ndarray
    step: np.ndarray
    obs: np.ndarray
    action: np.ndarray
    executed: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    is_success: np.ndarray
    termination_reason: np.ndarray
    settings: dict[str, Any]

    @property
    def pairs(self) -> int:
        """(observation, label) pairs: the decisions recorded."""
        return len(self.episode)


def _schema(obs_dim: int, action_dim: int, settings: dict[str, Any]) -> pa.Schema:
    size = {"obs": obs_dim, "action": action_dim, "executed": action_dim}
    fields = [pa.field(c, pa.list_(pa.float32(), size[c]) if c in size else SCALAR_TYPES[c]) for c in COLUMNS]
    return pa.schema(fields, metadata={METADATA_KEY: json.dumps({"format": FORMAT_VERSION, **settings})})


class DemoWriter:
    """Appends whole episodes to a demonstrations file; a row group per ``batch_episodes`` episodes, the rest
    (and the footer) on ``close``, which a ``with`` block calls on any exit, Ctrl-C included."""

    def __init__(self, path: Path, obs_dim: int, action_dim: int, settings: dict[str, Any],
                 batch_episodes: int) -> None:
        self.path, self.batch_episodes = path, batch_episodes
        self._schema = _schema(obs_dim, action_dim, settings)
        self._writer = pq.ParquetWriter(path, self._schema)
        self._pending: list[dict[str, Any]] = []

    def __enter__(self) -> DemoWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def add(self, episode: dict[str, Any]) -> None:
        """One episode's columns (``COLUMNS``: vectors as 2-d arrays, the rest as 1-d arrays of its length)."""
        self._pending.append(episode)
        if len(self._pending) >= self.batch_episodes:
            self.flush()

    def flush(self) -> None:
        if not self._pending:
            return
        arrays = []
        for field in self._schema:
            values = np.concatenate([np.asarray(e[field.name]) for e in self._pending])
            if field.name in VECTOR_COLUMNS:
                flat = pa.array(values.astype(np.float32, copy=False).reshape(-1))
                arrays.append(pa.FixedSizeListArray.from_arrays(flat, field.type.list_size))
            else:
                arrays.append(pa.array(values, type=field.type))
        self._writer.write_table(pa.Table.from_arrays(arrays, schema=self._schema))
        self._pending.clear()

    def close(self) -> None:
        try:
            self.flush()
        finally:
            self._writer.close()


def demo_settings(path: Path) -> dict[str, Any]:
    """The recording's settings from a demonstrations file's metadata (the rows stay unread); refuses a missing
    file and any other parquet file with one clear error."""
    if not path.is_file():
        raise ToolkitError(f"demonstrations file not found: {path}")
    try:
        metadata = pq.read_schema(path).metadata or {}
    except (pa.ArrowException, OSError) as exc:
        raise ToolkitError(f"{path} is not a demonstrations file of toolkit demos (not parquet: {exc})") from None
    if METADATA_KEY not in metadata:
        raise ToolkitError(f"{path} is not a demonstrations file of toolkit demos (no {METADATA_KEY.decode()} "
                           "metadata)")
    settings = json.loads(metadata[METADATA_KEY])
    if settings.get("format") != FORMAT_VERSION:
        raise ToolkitError(f"{path}: demonstrations format {settings.get('format')!r}, this toolkit reads "
                           f"{FORMAT_VERSION}: record them again")
    return settings


def read_demos(path: Path) -> Demos:
    """Every row of a demonstrations file (see the module docstring), checked to hold at least one episode."""
    settings = demo_settings(path)
    table = pq.read_table(path)
    if table.num_rows == 0:
        raise ToolkitError(f"{path} holds no demonstrated episodes")
    columns: dict[str, np.ndarray] = {}
    for name in COLUMNS:
        column = table.column(name).combine_chunks()
        if name in VECTOR_COLUMNS:
            flat = column.flatten().to_numpy()  # arrow's read-only buffer: copied, so torch may take it as is
            columns[name] = flat.reshape(table.num_rows, column.type.list_size).copy()
        else:
            columns[name] = column.to_numpy(zero_copy_only=False)
    return Demos(**columns, settings=settings)
