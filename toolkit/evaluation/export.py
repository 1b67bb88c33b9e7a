"""Export a run folder's episode table (the streaming ``episodes.csv`` log) to CSV or parquet.

The export is a clean copy of the log: cut-off last lines dropped, bool columns typed, ``error`` ''
for complete episodes. It goes to ``<run_dir>/export/episodes.<fmt>`` unless ``out`` is given.

Where it goes: a file is replaced atomically (through a link to it, the link kept), so a reader never sees half a
table; ``-`` streams it to stdout; a pipe, ``/dev/null`` or this process's own stdout or stderr (``/dev/stdout``)
is opened and written into, never replaced. Anything else that is not a file (a folder, another device) is
refused: renaming over it would destroy it, as ``--out /dev/stdout`` once replaced the system's link.
"""

from __future__ import annotations

import os
import stat
import sys
from pathlib import Path

import pandas as pd

from toolkit.errors import ToolkitError
from toolkit.evaluation.episode_log import normalize_dtypes, read_episodes

EXPORT_FORMATS: tuple[str, ...] = ("csv", "parquet")
STDOUT = "-"  # the conventional name of standard output as an output file
BINARY_FORMATS = ("parquet",)
STANDARD_STREAMS = (1, 2)  # stdout, stderr: what /dev/stdout and /dev/stderr open


def export_run(
    run_dir: str | os.PathLike[str], fmt: str = "csv", out: str | os.PathLike[str] | None = None
) -> Path | None:
    """Write the run's per-episode table as ``fmt`` (see :func:`export_table`)."""
    fmt = check_format(fmt)
    episodes = read_episodes(run_dir)
    return export_table(episodes, fmt, out if out is not None else Path(run_dir) / "export" / f"episodes.{fmt}")


def export_table(episodes: pd.DataFrame, fmt: str, out: str | os.PathLike[str]) -> Path | None:
    """Write ``episodes`` as ``fmt`` to ``out`` (the module docstring says how); returns the file written, or None
    where the table was streamed into stdout, a pipe or a device."""
    fmt = check_format(fmt)
    if os.fspath(out) == STDOUT:
        _refuse_binary_on_terminal(fmt, sys.stdout.isatty())
        data = _encode(episodes, fmt)
        sys.stdout.flush()
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
        return None
    path = Path(out)
    if _is_stream(path):
        data = _encode(episodes, fmt)
        try:
            with open(path, "ab") as sink:  # appending: never truncates what stdout or stderr already holds
                _refuse_binary_on_terminal(fmt, sink.isatty())
                sink.write(data)
        except OSError as error:
            raise ToolkitError(f"cannot write {path}: {error}") from None
        return None
    target = path.resolve()  # a link to a file: the file is replaced, the link kept
    tmp = target.with_name(target.name + ".tmp")
    data = _encode(episodes, fmt)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_bytes(data)
        tmp.replace(target)  # never leave a half-written export behind
    except OSError as error:
        tmp.unlink(missing_ok=True)
        raise ToolkitError(f"cannot write {path}: {error.strerror or error}") from None
    return path


def read_table(path: str | os.PathLike[str]) -> pd.DataFrame:
    """Read an exported ``.csv`` or ``.parquet`` back with the same dtypes as :func:`read_episodes`."""
    path = Path(path)
    if not path.is_file():
        raise ToolkitError(f"no such table: {path}")
    fmt = check_format(path.suffix.lstrip("."))
    return normalize_dtypes(pd.read_csv(path) if fmt == "csv" else pd.read_parquet(path))


def check_format(fmt: str) -> str:
    """``fmt`` normalised to one of ``EXPORT_FORMATS``, or a ToolkitError naming them."""
    normalized = str(fmt).strip().lower()
    if normalized not in EXPORT_FORMATS:
        raise ToolkitError(f"unknown export format {fmt!r}; choose one of {', '.join(EXPORT_FORMATS)}")
    return normalized


def _encode(episodes: pd.DataFrame, fmt: str) -> bytes:
    return episodes.to_parquet(index=False) if fmt == "parquet" else episodes.to_csv(index=False).encode("utf-8")


def _refuse_binary_on_terminal(fmt: str, terminal: bool) -> None:
    if terminal and fmt in BINARY_FORMATS:
        raise ToolkitError(f"{fmt} is binary and is not written to a terminal; redirect stdout to a file or a pipe, "
                           "or give --out FILE")


def _is_stream(path: Path) -> bool:
    """Whether ``path`` (links followed) is written into rather than replaced: a pipe, /dev/null, or this
    process's own stdout or stderr; False for a file or a new path; a ToolkitError for a folder or another
    device."""
    try:
        status = path.stat()
    except FileNotFoundError:
        return False
    except OSError as error:
        raise ToolkitError(f"cannot write {path}: {error}") from None
    if _is_standard_stream(status):
        return True
    mode = status.st_mode
    if stat.S_ISREG(mode):
        return False
    if stat.S_ISDIR(mode):
        raise ToolkitError(f"{path} is a folder; give a file path (or - for stdout)")
    if stat.S_ISFIFO(mode) or os.path.samestat(status, os.stat(os.devnull)):
        return True
    kind = "a character device" if stat.S_ISCHR(mode) else "a block device" if stat.S_ISBLK(mode) else "not a file"
    raise ToolkitError(f"{path} is {kind}; export writes a file, - (stdout), a pipe or {os.devnull}")


def _is_standard_stream(status: os.stat_result) -> bool:
    for fd in STANDARD_STREAMS:
        try:
            if os.path.samestat(status, os.fstat(fd)):
                return True
        except OSError:  # a closed stream
            continue
    return False
