"""How long-running work shows its progress: a bar on a terminal, plain lines in a log.

A bar redraws itself with carriage returns, which a log file keeps as one ever-growing line; so output that is not a
terminal gets newline-terminated ``toolkit: ...`` lines instead (docs/training.md, "What a training writes").
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable, Iterator
from typing import TextIO, TypeVar

T = TypeVar("T")

LINES = 10  # a log gets a line each time another tenth of the jobs is done, whatever their number


def on_terminal(stream: TextIO | None = None) -> bool:
    """Whether ``stream`` (default stderr, where progress goes) is a terminal, which can show a bar."""
    return (stream or sys.stderr).isatty()


def tracked(items: Iterable[T], desc: str | None, total: int | None = None, unit: str = "job") -> Iterable[T]:
    """``items`` as they come, their progress shown under ``desc`` (None: not shown): a tqdm bar on a terminal,
    else a line per tenth done. ``total`` for an iterable without a length."""
    if desc is None:
        return items
    if on_terminal():
        from tqdm import tqdm

        return tqdm(items, total=total, desc=desc, unit=unit)
    return _lines(items, desc, len(items) if total is None else total, unit)  # type: ignore[arg-type]


def _lines(items: Iterable[T], desc: str, total: int, unit: str) -> Iterator[T]:
    t0 = time.perf_counter()
    shown = 0  # tenths of the jobs already reported
    for done, item in enumerate(items, start=1):
        if done * LINES // max(total, 1) > shown or done == total:
            shown = done * LINES // max(total, 1)
            elapsed = time.perf_counter() - t0
            left = elapsed / done * max(total - done, 0)
            print(f"toolkit: {desc}: {done}/{total} {unit}s ({100 * done / max(total, 1):.0f}%), "
                  f"{duration(elapsed)} elapsed, ETA {duration(left)}", file=sys.stderr, flush=True)
        yield item


def duration(seconds: float) -> str:
    """A time span as a person reads it: seconds, minutes or hours."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
