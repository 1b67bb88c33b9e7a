"""A trial is one toolkit command line with its own run folder; run it, tell whether it finished, gather tables.

A trial runs the CLI's own code path (``toolkit.cli`` parses the argv and dispatches it), so its run folder is
exactly what the command would write, and the folder's checks hold unchanged: a folder holding another
experiment is refused, a folder with work in it is continued with ``--resume``. A trial is finished when its
folder's ``sweep_trial.json`` says the same argv ran to the end; anything else is run (again).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import sys
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from toolkit.errors import ToolkitError
from toolkit.sweep.spec import SweepSpec, command_options, option_argv

MARKER = "sweep_trial.json"  # in the trial's run folder: the argv that ran to the end
GATHERED = ("highway", "parking")  # commands whose per-episode tables the sweep gathers and aggregates
BOOKKEEPING = ("episode", "seed", "steps", "training_seed", "deterministic", "trial")


@dataclass(frozen=True)
class Trial:
    """One command line of the sweep (picklable: it travels to worker processes and Ray tasks)."""

    name: str
    command: str
    options: tuple[str, ...]  # the command's argv after the command words, without --out/--resume
    folder: str  # absolute: the driver's own reads and writes do not depend on its working directory
    log: str
    cpus: float = 1.0
    labels: dict[str, Any] = field(default_factory=dict)  # the axis values that tell it from its block's others
    cwd: str = field(default_factory=os.getcwd)  # the sweep's directory: relative paths in options mean the same

    @property
    def argv(self) -> list[str]:
        """The command line, its folder relative to ``cwd`` where it lies inside (a trial runs there): what its
        records (run.json, sweep_trial.json, phase.json) name is what a user types, not this machine's path."""
        inside = Path(self.cwd) in Path(self.folder).parents
        out = os.path.relpath(self.folder, self.cwd) if inside else self.folder
        return [*self.command.split(), *self.options, "--out", out, "--no-progress"]


@dataclass
class Outcome:
    """How a trial ended: ``ok``, ``skipped`` (finished earlier), ``refused`` (bad input), ``crashed`` or
    ``interrupted`` (Ctrl-C)."""

    status: str
    wall_s: float = 0.0
    message: str = ""
    attempts: int = 0

    @property
    def succeeded(self) -> bool:
        return self.status in ("ok", "skipped")


def grid_trials(spec: SweepSpec) -> list[Trial]:
    """Every ``[[grid]]``/``[[trial]]`` experiment as a trial; two with one name are refused."""
    root = spec.out.absolute()
    trials: list[Trial] = []
    for block in spec.blocks:
        actions = command_options(block.command)
        for options, labels in block.expand():
            name = trial_name(block.name, labels)
            trials.append(Trial(name, block.command, tuple(option_argv(actions, options)),
                                str(root / "trials" / name), str(root / "logs" / f"{name}.log"), block.cpus,
                                {k: _label(v) for k, v in labels.items()}))
    seen: set[str] = set()
    for t in trials:
        if t.name in seen:
            raise ToolkitError(f"{spec.source}: two trials are named {t.name!r}; give their blocks distinct names "
                               "(name = \"...\")")
        seen.add(t.name)
    return trials


def trial_name(prefix: str, labels: dict[str, Any]) -> str:
    """``highway_style=comfort_seed=0``: the block's name and the axis values, safe as a folder name."""
    parts = [prefix, *(f"{k}={_label(v)}" for k, v in labels.items())]
    return re.sub(r"[^A-Za-z0-9_.=,+-]", "-", "_".join(parts))


def _label(value: Any) -> str:
    if isinstance(value, list):
        return ",".join(map(str, value))
    if isinstance(value, dict):
        return json.dumps(value, sort_keys=True, separators=(",", ":"))
    return str(value)


def finished(trial: Trial) -> dict[str, Any] | None:
    """The marker of a trial that ran this exact argv to the end, else None."""
    marker = Path(trial.folder) / MARKER
    if not marker.is_file():
        return None
    with contextlib.suppress(json.JSONDecodeError):
        done = json.loads(marker.read_text())
        if done.get("argv") == trial.argv and done.get("status") == "ok":
            return done
    return None


def has_work(folder: Path) -> bool:
    """Whether a command ran into the folder before (then the trial continues it with ``--resume``)."""
    return (folder / "run.json").is_file() or any(folder.glob("seed*"))


def run_trial(trial: Trial, attempt: int) -> Outcome:
    """Run one attempt of the trial here, its output appended to its log; never raises (a worker's entry point).

    A refusal (bad input, a folder of another experiment) is ``refused`` and not retried; any other exception is
    ``crashed``, its traceback in the log.
    """
    from toolkit.cli import _dispatch, build_parser
    from toolkit.runinfo import record_command

    if os.path.isdir(trial.cwd):
        os.chdir(trial.cwd)
    folder = Path(trial.folder)
    argv = trial.argv + (["--resume"] if has_work(folder) else [])
    t0 = time.perf_counter()
    with _output_to(Path(trial.log)):
        print(f"== {trial.name}: attempt {attempt}: toolkit {' '.join(argv)}", flush=True)
        try:
            args = build_parser().parse_args(argv)
            record_command(argv)
            code = _dispatch(args)
        except ToolkitError as exc:
            print(f"toolkit: error: {exc}", file=sys.stderr, flush=True)
            return Outcome("refused", time.perf_counter() - t0, str(exc), attempt)
        except SystemExit as exc:  # argparse: the spec's checks should have caught it
            return Outcome("refused", time.perf_counter() - t0, f"the command line was refused (exit {exc.code})",
                           attempt)
        except Exception as exc:  # noqa: BLE001 - a crash of the trial, reported and retried by the sweep
            traceback.print_exc()
            sys.stderr.flush()
            return Outcome("crashed", time.perf_counter() - t0, f"{type(exc).__name__}: {exc}", attempt)
        wall = time.perf_counter() - t0
        if code != 0:
            return Outcome("crashed", wall, f"exit code {code}", attempt)
    from toolkit.experiments.rundir import write_json
    from toolkit.runinfo import utc_now

    write_json(folder / MARKER, {"argv": trial.argv, "status": "ok", "wall_time_s": round(wall, 1),
                                 "attempt": attempt, "finished_utc": utc_now()})
    return Outcome("ok", wall, "", attempt)


@contextlib.contextmanager
def _output_to(log: Path) -> Iterator[None]:
    """Send this process's stdout and stderr (also of its env subprocesses) to ``log``, appending."""
    log.parent.mkdir(parents=True, exist_ok=True)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with log.open("a") as handle:
        os.dup2(handle.fileno(), 1)
        os.dup2(handle.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def trial_episodes(trial: Trial) -> pd.DataFrame | None:
    """The per-episode rows of a finished highway or parking trial, with ``trial`` and its axis values."""
    from toolkit.evaluation import read_episodes

    if trial.command not in GATHERED:
        return None
    folder = Path(trial.folder)
    chunks = sorted({*folder.glob("seed*/eval*/chunk*"), *folder.glob("seed*/eval*/*/chunk*")})
    if not chunks:
        return None
    rows = pd.concat([read_episodes(c) for c in chunks], ignore_index=True)
    rows.insert(0, "trial", trial.name)
    for key, value in trial.labels.items():
        if key not in rows.columns and key != "seed":
            rows[key] = value
    return rows


def gather(trials: list[Trial], outcomes: dict[str, Outcome], out: Path) -> list[Path]:
    """Write the sweep's ``episodes.csv`` and ``aggregated.csv`` (CIs over seeds, ``toolkit.evaluation``) per
    command, and ``table.md`` beside Table 3.4 when the sweep is highway styles; returns the files written."""
    from toolkit.evaluation import TABLE_3_4, aggregate, render_comparison

    written: list[Path] = []
    for command in GATHERED:
        chosen = [t for t in trials if t.command == command and outcomes.get(t.name, Outcome("")).succeeded]
        frames = [f for t in chosen if (f := trial_episodes(t)) is not None]
        if not frames:
            continue
        rows = pd.concat(frames, ignore_index=True)
        axes = list(dict.fromkeys(k for t in chosen for k in t.labels if k != "seed"))
        by = [k for k in axes if k in rows.columns] or (["layout_eval"] if command == "parking" else ["style"])
        if command == "parking" and "layout_eval" not in by:
            by.append("layout_eval")
        rows[by] = rows[by].fillna("")
        metrics = [c for c in rows.columns if c not in (*BOOKKEEPING, *by, *axes)
                   and (pd.api.types.is_numeric_dtype(rows[c]) or pd.api.types.is_bool_dtype(rows[c]))]
        table = aggregate(rows, by=by, metrics=metrics, seed_column="training_seed")
        suffix = "" if len({t.command for t in trials} & set(GATHERED)) == 1 else f"_{command}"
        episodes_file, aggregated_file = out / f"episodes{suffix}.csv", out / f"aggregated{suffix}.csv"
        rows.to_csv(episodes_file, index=False)
        table.to_csv(aggregated_file, index=False)
        written += [episodes_file, aggregated_file]
        if command == "highway" and by == ["style"]:
            seeds = rows.groupby("style")["training_seed"].nunique().min()
            per_seed = rows.groupby(["style", "training_seed"]).size().min()
            md = out / f"table{suffix}.md"
            md.write_text(render_comparison(table, TABLE_3_4, level="seeds" if seeds > 1 else "episodes",
                                            episodes=(int(per_seed), int(seeds))) + "\n")
            written.append(md)
    return written
