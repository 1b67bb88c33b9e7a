"""The check every report makes before it writes anything: its results folder is there.

Each report then refuses a folder holding none of the files it reads (its own message says which), so that a
mistyped ``--results`` gives one error line rather than a traceback or an empty REPORT.md.
"""

from __future__ import annotations

from pathlib import Path

from toolkit.errors import ToolkitError


def results_folder(results: Path) -> Path:
    """``results``, or a ToolkitError naming it if it is not an existing folder."""
    if not results.exists():
        raise ToolkitError(f"results folder {results} does not exist")
    if not results.is_dir():
        raise ToolkitError(f"results folder {results} is a file, not a folder")
    return results
