"""A run folder is one experiment: it records its settings and refuses a command that does not match them.

A command's *settings* are everything that changes what it trains (experiment, style or layout, actions, the
fully resolved env config, PPO settings, timesteps, the source model's content): they are written into
``run.json`` before any work and compared on every later command into the folder. A difference is refused with
one line naming the differing settings; ``--force`` discards the folder's contents and starts afresh.
Evaluation-only settings (episodes, evaluation seed, sampling) do not belong to them: each combination gets its
own evaluation folder (``evaluation_dir``), so two evaluations of one model never share rows. Seeds do not
either: a folder may gain seeds, each trained with the same settings.

One process at a time: a command holds an exclusive lock on ``<out>/.lock`` for its whole run (released by the
kernel if the process dies), so a second writer is refused instead of interleaving rows.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from toolkit.config_values import REPO as REPO  # re-exported: the settings' paths are relative to it
from toolkit.config_values import resolved as resolved  # re-exported: how every run records its configs
from toolkit.errors import ToolkitError

RUN_FILE = "run.json"
LOCK_FILE = ".lock"
COMPACTED = "episodes.parquet"  # toolkit.evaluation.compact: a finished run, its chunks merged
# Settings a --resume may raise: it continues the same training to a longer target.
RESUMABLE = ("timesteps_per_seed",)
# Settings kept per training seed ({seed: sha256}): a command with another seed extends the folder.
PER_SEED = ("model_sha256", "from_model_sha256", "victim_sha256")
# run.json of folders written before settings were recorded: these top-level fields mean the same.
LEGACY_FIELDS = ("experiment", "style", "actions", "layout", "recipe", "observation", "timesteps_per_seed", "ppo",
                 "env_overrides")


@contextlib.contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold ``out``'s lock; a second toolkit process writing the same folder is refused at once."""
    out.mkdir(parents=True, exist_ok=True)
    handle = (out / LOCK_FILE).open("a+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = handle.read().strip() or "?"
        handle.close()
        raise ToolkitError(f"run folder {out} is in use by another toolkit process (pid {holder}); wait for it to "
                           "finish or choose another --out") from None
    try:
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        yield
    finally:
        fcntl.flock(handle, fcntl.LOCK_UN)
        handle.close()


def claim(out: Path, settings: Mapping[str, Any], *, resume: bool = False, force: bool = False) -> dict[str, Any]:
    """Make ``out`` the folder of the experiment ``settings`` describes, or refuse (call it under ``locked``).

    A new folder records them; a folder holding the same experiment is reused (resumed, or extended); one
    holding another experiment is refused, unless ``force``, which empties it first. ``resume`` into a
    folder with nothing trained in it is refused: a silent fresh start would pass for a continuation.
    Returns the settings recorded, which hold every seed's model so far (``PER_SEED``): the run's ``run.json``
    is to carry them, not only this command's.
    """
    if force:
        _empty(out)
    if (out / COMPACTED).is_file():
        raise ToolkitError(f"{out} is a compacted run folder (its episodes in {COMPACTED}, as results/ keeps them): "
                           "run into a new --out, or --force to discard it")
    run_file = out / RUN_FILE
    recorded = _read_run_file(run_file)
    has_work = recorded is not None or any(out.glob("seed*"))
    if resume and not has_work:
        raise ToolkitError(f"--resume: {out} holds no run to resume (drop --resume to start one there)")
    if recorded is not None:
        differing = differences(recorded, settings, resume=resume)
        if differing:
            shown = "; ".join(differing[:4]) + (f"; and {len(differing) - 4} more" if len(differing) > 4 else "")
            raise ToolkitError(f"run folder {out} holds another experiment ({shown}): choose a new --out, or "
                               "--force to discard it")
    previous = json.loads(run_file.read_text()) if run_file.is_file() else {}
    merged = dict(settings)
    for key in PER_SEED:  # the folder's seeds so far and this command's
        if key in settings and recorded is not None and isinstance(recorded.get("settings", {}).get(key), dict):
            merged[key] = {**recorded["settings"][key], **settings[key]}
    write_json(run_file, {**previous, "settings": merged})
    return merged


def differences(recorded: Mapping[str, Any], settings: Mapping[str, Any], *, resume: bool = False) -> list[str]:
    """``"key: recorded -> new"`` for each setting that differs from what the folder's ``run.json`` holds.

    One entry per top-level setting (its first differing field), those set on both sides first, so the line
    names what matters (``style: "aggressive" -> "standard"``) before what follows from it. A ``run.json``
    without recorded settings (older folders) is compared on the fields it has (``LEGACY_FIELDS``), keys
    missing on either side being unknown rather than different; a setting the folder predates is no difference
    while it is off (False or None), as the folder ran without it.
    """
    legacy = "settings" not in recorded
    old = {k: recorded[k] for k in LEGACY_FIELDS if k in recorded} if legacy else recorded["settings"]
    flat_old, flat_new = _flatten(old), _flatten(settings)
    keys = flat_old.keys() & flat_new.keys() if legacy else flat_old.keys() | flat_new.keys()
    first: dict[str, str] = {}
    for key in sorted(keys):
        a, b = flat_old.get(key), flat_new.get(key)
        top = key.split(".")[0]
        new_seed = top in PER_SEED and (a is None or b is None)  # a seed only one side has: not a difference
        # a setting added after the folder was written, here off (False/None): the folder ran without it too
        added_off = key not in flat_old and b in (False, None) and not legacy
        if a != b and top not in first and not (resume and top in RESUMABLE) and not new_seed and not added_off:
            first[top] = key
    both_set = sorted(first, key=lambda top: flat_old.get(first[top]) is None or flat_new.get(first[top]) is None)
    return [f"{first[t]}: {_show(flat_old.get(first[t]))} -> {_show(flat_new.get(first[t]))}" for t in both_set]


def write_json(path: Path, value: Mapping[str, Any]) -> None:
    """Write atomically (a kill mid-write leaves the old file, never half a file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(value, indent=2, default=str) + "\n")
    tmp.replace(path)


def _read_run_file(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        value = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ToolkitError(f"{path} is not valid JSON ({exc}): repair it, or --force to discard the folder") from None
    return value if isinstance(value, dict) else None


def _empty(out: Path) -> None:
    for child in out.iterdir():
        if child.name == LOCK_FILE:
            continue
        if child.is_dir() and not child.is_symlink():
            shutil.rmtree(child)
        else:
            child.unlink()


def _flatten(value: Any, prefix: str = "") -> dict[str, Any]:
    """Nested mappings as dotted keys; lists and tuples compare alike (JSON has only lists)."""
    if isinstance(value, Mapping):
        flat: dict[str, Any] = {}
        for key, item in value.items():
            flat.update(_flatten(item, f"{prefix}{key}."))
        return flat
    if isinstance(value, tuple):
        value = list(value)
    return {prefix.rstrip("."): json.loads(json.dumps(value, default=str))}


def _show(value: Any) -> str:
    text = "unset" if value is None else json.dumps(value, default=str)
    return text if len(text) <= 40 else text[:37] + "..."
