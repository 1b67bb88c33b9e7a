"""The settings a trained model's own run recorded, for an evaluation of it (``--model``) to take.

A model trained by ``toolkit highway`` or ``toolkit parking`` lies in its run folder, ``<out>/seed<k>/model.zip``
(its checkpoints under ``<out>/seed<k>/checkpoints/``), and ``<out>/run.json`` records what it was trained with:
the style or layout, the action space or observation, the env overrides. Evaluated without them, an aggressive
agent would be driven by the standard executor and filed as the Standard row, silently. So a ``--model`` command
takes each of these settings from the record unless it gives it; one given that contradicts the record is refused.
A model with no record (copied out of its folder, or trained elsewhere) keeps the command's defaults, as does one
whose run was another experiment (an adversarial run's victim: its run records the scene, not these options).
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from toolkit.errors import ToolkitError
from toolkit.experiments.common import seed_path
from toolkit.experiments.rundir import RUN_FILE

SEED_FOLDER = re.compile(r"seed\d+")  # <out>/seed<k>/: one training seed's folder in every run folder


def run_record_file(model: Path) -> Path | None:
    """The ``run.json`` of the run folder ``model`` was trained in (the one holding its nearest ``seed<k>``
    folder), or None."""
    for folder in model.absolute().parents:
        if SEED_FOLDER.fullmatch(folder.name):
            record = folder.parent / RUN_FILE
            return record if record.is_file() else None
    return None


def recorded_settings(model: Path, seeds: Sequence[int], experiment: str, names: Sequence[str]) -> dict[str, Any]:
    """The settings ``names`` as the run of each seed's ``model`` ('{seed}' in the path: one per seed) recorded
    them, where that run was an ``experiment`` run; {} where none was. Seeds whose runs disagree are refused."""
    found: dict[int, tuple[Path, dict[str, Any]]] = {}
    for seed in seeds:
        path = seed_path(model, seed)
        assert path is not None
        record_file = run_record_file(path)
        if record_file is None:
            continue
        try:
            record = json.loads(record_file.read_text())
        except json.JSONDecodeError as exc:
            raise ToolkitError(f"{record_file}, the run record of {path}, is not valid JSON ({exc})") from None
        settings = record.get("settings", record)  # a folder written before settings were: the same fields on top
        if settings.get("experiment") == experiment:
            found[seed] = (record_file, {name: settings[name] for name in names if name in settings})
    records = list(found.values())
    for record_file, values in records[1:]:
        if values != records[0][1]:
            raise ToolkitError(f"the --model files of --seed {', '.join(map(str, found))} come from runs with other "
                               f"settings ({records[0][0]} and {record_file}): evaluate them one run at a time")
    return records[0][1] if records else {}


def settled(given: Mapping[str, Any], recorded: Mapping[str, Any], options: Mapping[str, str],
            model: Path) -> dict[str, Any]:
    """Each setting as the command gives it (None: not given), else as ``recorded``; one given otherwise than
    recorded is refused, naming both (``options``: each setting's CLI option)."""
    for name, value in given.items():
        if value is not None and name in recorded and value != recorded[name]:
            option = options[name]
            raise ToolkitError(f"{option} {value} contradicts the model's run record ({model} was trained with "
                               f"{name} {recorded[name]!r}): drop {option} to evaluate it as it was trained")
    return {name: recorded.get(name) if value is None else value for name, value in given.items()}
