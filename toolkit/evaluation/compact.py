"""Compact a finished run folder into the form ``results/`` commits.

A run records its evaluation in resumable 100-episode chunks (``seed*/eval/chunk*/episodes.csv``,
``seed*/eval/<layout>/chunk*/episodes.csv`` for parking, ``eval/<layout>/chunk*/episodes.csv`` for a planner,
``victim*/eval/<assist>/chunk*/episodes.csv`` for the dynamic test)
and its training episodes in ``seed*/training_episodes.csv`` (an adversarial cycle's phases:
``seed*/cycle*/<side>/``): working formats, right for a run in progress. :func:`compact_run` turns a finished
run into what is committed:

* every chunk of every seed merged into one ``<run>/episodes.parquet`` (zstd), in the order
  :func:`toolkit.experiments.common.collect_episodes` reads them, so every table built from it is the same;
  each chunk's folder, row count and model hash (``model.sha256``) are kept in the file's metadata
  (``toolkit.chunks``, read by :func:`compacted_chunks`);
* each ``training_episodes.csv`` converted to ``training_episodes.parquet`` beside it
  (:func:`toolkit.evaluation.curves.read_training_log` reads either);
* the chunk folders, the training CSVs, ``checkpoints/`` and ``tb/`` deleted.

Each parquet file is read back and compared with the table it was written from before anything is deleted.
A compacted run is final: the run commands refuse it as an ``--out`` (``toolkit.experiments.rundir.claim``), and
the readers refuse a folder holding both a parquet and chunks.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from toolkit.errors import ToolkitError
from toolkit.evaluation.curves import TRAINING_LOG_CSV, TRAINING_LOG_PARQUET
from toolkit.evaluation.episode_log import concat_episodes, read_episodes

EPISODES_PARQUET = "episodes.parquet"
# highway; parking (one folder per layout); toolkit plan (a planner has no training seed)
CHUNK_PATTERNS = ("seed*/eval/chunk*", "seed*/eval/*/chunk*", "eval/*/chunk*", "victim*/eval/*/chunk*")
DROPPED_DIRS = ("checkpoints", "tb")  # in each seed folder: intermediate models, TensorBoard events
COMPRESSION = "zstd"
CHUNKS_METADATA = b"toolkit.chunks"
MODEL_STAMP = "model.sha256"  # the stamp toolkit.experiments.common.evaluate_chunk leaves in each chunk


@dataclass(frozen=True)
class Compaction:
    """What :func:`compact_run` did to one run folder (all zero: it was compacted already)."""

    run: Path
    episodes: int  # rows written to episodes.parquet
    chunks: int  # chunk folders merged and deleted
    training_logs: int  # training_episodes.csv files converted
    dropped_dirs: int  # checkpoints/ and tb/ folders deleted
    bytes_removed: int  # size of the deleted files
    bytes_written: int  # size of the parquet files written

    @property
    def changed(self) -> bool:
        return bool(self.chunks or self.training_logs or self.dropped_dirs)

    def summary(self) -> str:
        if not self.changed:
            return f"{self.run}: already compacted"
        parts = []
        if self.chunks:
            parts.append(f"{self.episodes} episodes from {self.chunks} chunks -> {EPISODES_PARQUET}")
        if self.training_logs:
            parts.append(f"{self.training_logs} training logs -> {TRAINING_LOG_PARQUET}")
        if self.dropped_dirs:
            parts.append(f"{self.dropped_dirs} checkpoints/tb folders deleted")
        return (f"{self.run}: " + ", ".join(parts)
                + f" ({self.bytes_removed / 1e6:.1f} MB removed, {self.bytes_written / 1e6:.1f} MB written)")


def evaluation_chunks(run: Path) -> list[Path]:
    """The run's chunk folders, sorted as ``collect_episodes`` reads them; one layout of them only.

    Evaluation folders other than ``eval`` (``eval-<settings>``) are refused: their episodes are other
    evaluations, which one ``episodes.parquet`` must not mix.
    """
    other = sorted(p.relative_to(run).as_posix() for p in run.glob("seed*/eval?*") if p.is_dir())
    if other:
        raise ToolkitError(f"{run} holds evaluation folders compact does not merge yet: {', '.join(other[:3])}")
    found = [sorted(p for p in run.glob(pattern) if p.is_dir()) for pattern in CHUNK_PATTERNS]
    layouts = [pattern for pattern, chunks in zip(CHUNK_PATTERNS, found, strict=True) if chunks]
    if len(layouts) > 1:
        raise ToolkitError(f"{run} holds chunks of several layouts ({' and '.join(layouts)}); it is not one run")
    return next((chunks for chunks in found if chunks), [])


def read_compacted_episodes(run: str | os.PathLike[str]) -> pd.DataFrame:
    """A compacted run's per-episode table (``<run>/episodes.parquet``)."""
    path = Path(run) / EPISODES_PARQUET
    if not path.is_file():
        raise ToolkitError(f"no {EPISODES_PARQUET} in {run}")
    return pd.read_parquet(path)


def compacted_chunks(run: str | os.PathLike[str]) -> list[dict]:
    """The chunks an ``episodes.parquet`` was merged from: folder, rows and model sha256 (None if unstamped)."""
    import pyarrow.parquet as pq

    metadata = pq.read_schema(Path(run) / EPISODES_PARQUET).metadata or {}
    return json.loads(metadata.get(CHUNKS_METADATA, b"[]"))


def compact_run(run: str | os.PathLike[str]) -> Compaction:
    """Compact one run folder in place (see the module docstring); a compacted folder is left as it is.

    A folder with nothing to compact and nothing compacted, one holding both compacted files and new chunks or
    training CSVs, and a parquet file that does not read back equal are refused with a ToolkitError before
    anything is deleted.
    """
    run = Path(run)
    if not run.is_dir():
        raise ToolkitError(f"run folder {run} does not exist")
    chunks = evaluation_chunks(run)
    # seed*/**: a seed's own training and each phase of an adversarial cycle (seed*/cycle*/<side>/)
    logs = sorted(run.glob(f"seed*/**/{TRAINING_LOG_CSV}"))
    dropped = sorted(p for name in DROPPED_DIRS for p in run.glob(f"seed*/**/{name}") if p.is_dir())
    episodes_file = run / EPISODES_PARQUET
    if chunks and episodes_file.exists():
        raise ToolkitError(f"{run} holds {EPISODES_PARQUET} and evaluation chunks recorded beside it; "
                           f"delete one of them first")
    for log in logs:
        if log.with_suffix(".parquet").exists():
            raise ToolkitError(f"{log.parent} holds {TRAINING_LOG_PARQUET} and {TRAINING_LOG_CSV}; "
                               "delete one of them first")
    if not (chunks or logs or dropped):
        if episodes_file.is_file() or any(run.glob(f"seed*/**/{TRAINING_LOG_PARQUET}")):
            return Compaction(run, 0, 0, 0, 0, 0, 0)
        raise ToolkitError(f"nothing to compact in {run}: no evaluation chunks ({', '.join(CHUNK_PATTERNS)}), "
                           f"no seed*/{TRAINING_LOG_CSV}, no seed*/checkpoints or seed*/tb")

    # Write and check every parquet file first, so a failure deletes (and replaces) nothing.
    pending: list[tuple[Path, Path]] = []  # (checked temporary file, its final path)
    episodes = 0
    try:
        if chunks:
            frames = [read_episodes(c) for c in chunks]
            table = concat_episodes(frames)  # as collect_episodes reads the chunks
            provenance = [{"chunk": c.relative_to(run).as_posix(), "rows": len(f), "model_sha256": _stamp(c)}
                          for c, f in zip(chunks, frames, strict=True)]
            pending.append((_write_checked(table, episodes_file, {CHUNKS_METADATA: json.dumps(provenance).encode()}),
                            episodes_file))
            episodes = len(table)
        for log in logs:
            target = log.with_suffix(".parquet")
            pending.append((_write_checked(pd.read_csv(log), target), target))
    except BaseException:
        for tmp, _ in pending:
            tmp.unlink()
        raise
    for tmp, target in pending:
        tmp.replace(target)

    removed = [*chunks, *logs, *dropped]
    bytes_removed = sum(_size(p) for p in removed)
    for path in removed:
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()
    # eval/<layout>/ and eval/ once their chunks are gone, if nothing else is in them
    emptied = {p for c in chunks for p in c.relative_to(run).parents if len(p.parts) >= 2}
    for folder in sorted(emptied, key=lambda p: len(p.parts), reverse=True):
        if (run / folder).is_dir() and not any((run / folder).iterdir()):
            (run / folder).rmdir()
    return Compaction(run, episodes, len(chunks), len(logs), len(dropped), bytes_removed,
                      sum(target.stat().st_size for _, target in pending))


def _stamp(chunk: Path) -> str | None:
    stamp = chunk / MODEL_STAMP
    return stamp.read_text(encoding="utf-8").strip() if stamp.is_file() else None


def _write_checked(table: pd.DataFrame, path: Path, metadata: dict[bytes, bytes] | None = None) -> Path:
    """Write ``table`` as zstd parquet beside ``path`` and return that file, refused unless it reads back equal."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrow = pa.Table.from_pandas(table, preserve_index=False)
    if metadata:
        arrow = arrow.replace_schema_metadata({**(arrow.schema.metadata or {}), **metadata})
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(arrow, tmp, compression=COMPRESSION)
    try:
        back = pd.read_parquet(tmp)
        pd.testing.assert_frame_equal(back, table, check_exact=True)
    except AssertionError as error:
        tmp.unlink()
        raise ToolkitError(f"{path} would not read back as the table it holds; nothing deleted: {error}") from None
    return tmp


def _size(path: Path) -> int:
    if path.is_file():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())

