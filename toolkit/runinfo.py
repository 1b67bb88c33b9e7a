"""Run metadata written beside every result: command, commit, seeds, steps, wall time, machine."""

from __future__ import annotations

import contextlib
import json
import os
import platform
import shlex
import subprocess
import sys
from collections.abc import Sequence
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

_COMMAND: list[str] | None = None  # the toolkit argv this process runs (set by the CLI and by a sweep's trial)

PACKAGES = ("torch", "stable-baselines3", "gymnasium", "libsumo", "eclipse-sumo", "pymunk", "numpy", "pandas")


def git_commit() -> str:
    """HEAD, with ``-dirty`` when tracked files outside ``results/`` differ from it (runs rewrite results)."""
    root = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!results"],
            cwd=root, capture_output=True, text=True,
        ).stdout.strip()
        return commit + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def machine() -> dict[str, Any]:
    versions = {}
    for name in PACKAGES:
        with contextlib.suppress(metadata.PackageNotFoundError):
            versions[name] = metadata.version(name)
    return {
        "host": platform.node(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "packages": versions,
    }


def utc_now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def record_command(argv: Sequence[str]) -> None:
    """Remember the toolkit command this process runs, for ``run.json``: a sweep trial in a Ray worker or pool
    process, or ``toolkit.cli.main(argv)`` called from Python, has another ``sys.argv`` than the command."""
    global _COMMAND
    _COMMAND = [str(a) for a in argv]


def command_line() -> str:
    """The command this process runs, as a user would type it."""
    if _COMMAND is not None:
        return shlex.join(["toolkit", *_COMMAND])
    if Path(sys.argv[0]).name == "toolkit":
        return shlex.join(["toolkit", *sys.argv[1:]])
    return shlex.join(sys.argv)


def write_metadata(path: Path, **fields: Any) -> None:
    """Write ``run.json``; the command line and environment facts are added to ``fields``."""
    info = {
        "command": command_line(),
        "git_commit": fields.pop("git_commit", None) or git_commit(),
        "finished_utc": utc_now(),
        **fields,
        "machine": machine(),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(info, indent=2, default=str) + "\n")
