"""Run metadata written beside every result: command, commit, seeds, steps, wall time, machine."""

from __future__ import annotations

import contextlib
import json
import os
import platform
import shlex
import subprocess
import sys
from collections.abc import Mapping, Sequence
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

_COMMAND: list[str] | None = None  # the toolkit argv this process runs (set by the CLI and by a sweep's trial)
REPO = Path(__file__).resolve().parents[1]
CLI_SCRIPT = REPO / "toolkit" / "cli.py"  # `python toolkit/cli.py ...` (argv[0] its path) runs `toolkit ...`

PACKAGES = ("torch", "stable-baselines3", "gymnasium", "libsumo", "eclipse-sumo", "pymunk", "numpy", "pandas")


def git_commit() -> str:
    """HEAD, with ``-dirty`` when tracked files outside ``results/`` differ from it (runs rewrite results)."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!results"],
            cwd=REPO, capture_output=True, text=True,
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
    """The command this process runs as a user types it from the repository root: ``toolkit ...``, with paths
    inside the repository relative to it (a record names no machine's checkout); paths outside it as given."""
    if _COMMAND is not None:
        argv = ["toolkit", *_COMMAND]
    elif Path(sys.argv[0]).name == "toolkit" or Path(sys.argv[0]).resolve() == CLI_SCRIPT:
        argv = ["toolkit", *sys.argv[1:]]
    else:
        argv = list(sys.argv)
    return shlex.join(map(repo_relative, argv))


def repo_relative(arg: str) -> str:
    """An argument naming an absolute path inside the repository, alone or after ``=`` (``--out=P``,
    ``--victim name=P``), with that path relative to the repository; any other argument unchanged."""
    name, sep, value = arg.partition("=")
    for head, text in (("", arg), (name + sep, value)):
        relative = _in_repo(text)
        if relative is not None:
            return head + relative
    return arg


def _in_repo(text: str) -> str | None:
    """``text``, an absolute path inside the repository, relative to it; None for any other text."""
    if not os.path.isabs(text):
        return None
    path = Path(os.path.abspath(text))  # lexical: a folder not made yet (a new --out) counts
    for root in (REPO, Path(os.path.abspath(__file__)).parents[1]):  # the checkout resolved, and as imported
        if path == root or root in path.parents:
            return path.relative_to(root).as_posix()
    return None


def recorded_wall_time(record: Mapping[str, Any]) -> float | None:
    """What a finished run took, from its ``run.json``: ``total_wall_time_s`` times only the last command into the
    folder, so the training earlier commands did there (a resumed run, seeds added later) is taken from each seed's
    and phase's own ``wall_time_s``; None where the record holds no wall time (a report of other runs)."""
    total = record.get("total_wall_time_s")
    if total is None:
        return None
    trained_last = record.get("training_wall_time_s", total - record.get("eval_wall_time_s", total))
    phases = [phase for seed in (record.get("phases") or {}).values() for phase in seed]
    trained = sum(part.get("wall_time_s") or 0.0 for part in (*(record.get("training") or {}).values(), *phases))
    return total - trained_last + max(trained_last, trained)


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
