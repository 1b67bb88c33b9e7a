"""``toolkit sweep FILE``: a grid or list of toolkit commands, or an Optuna search, as one resumable command.

The sweep folder (``[sweep] out``, default ``runs/sweeps/<name>``) holds ``trials/<trial>/`` (each trial's run
folder, exactly as its command line writes it), ``logs/<trial>.log`` (its output, all attempts), ``sweep.json``
(each trial's status, attempts, wall time, updated as they end) and the gathered ``episodes.csv``,
``aggregated.csv`` (CIs over training seeds) and, for a grid of highway styles, ``table.md`` beside Table 3.4.
A search adds ``study.db`` (unless the study is stored elsewhere) and ``search.csv``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from toolkit.errors import ToolkitError
from toolkit.experiments.rundir import locked, write_json
from toolkit.runinfo import utc_now
from toolkit.sweep.backends import LocalBackend, RayBackend, make_backend, run_trials
from toolkit.sweep.spec import SweepSpec, load_spec
from toolkit.sweep.trials import Outcome, Trial, gather, grid_trials, run_trial

__all__ = ["LocalBackend", "RayBackend", "SweepSpec", "load_spec", "run_grid", "run_sweep", "run_trials"]


def run_sweep(args: argparse.Namespace) -> int:
    """The ``toolkit sweep`` subcommand: 0 when every trial succeeded, 1 when some failed (reported)."""
    spec = load_spec(args.file)
    if args.out is not None:
        spec = _with(spec, out=args.out)
    workers = spec.workers if args.workers is None else args.workers  # the file's checked: load_spec
    retries = spec.retries if args.retries is None else args.retries
    if workers < 1:
        raise ToolkitError(f"--workers must be at least 1, got {workers}")
    if retries < 0:
        raise ToolkitError(f"--retries must be at least 0, got {retries}")
    if args.search is not None:
        if spec.search is None:
            raise ToolkitError(f"{spec.source} declares no [search]; drop --search to run its grid")
        if args.search < 1:
            raise ToolkitError(f"--search takes the number of trials (at least 1), got {args.search}")
        return _search(spec, args, workers, retries)
    if not spec.blocks:
        raise ToolkitError(f"{spec.source} declares only a [search]: run it with --search N")
    backend = make_backend(args.ray, workers)
    try:
        outcomes = run_grid(spec, backend, retries)
    finally:
        backend.close()
    return 0 if all(o.succeeded for o in outcomes.values()) else 1


def run_grid(spec: SweepSpec, backend: Any, retries: int, fn: Any = run_trial) -> dict[str, Outcome]:
    """Run the grid's trials, write ``sweep.json`` as they end, gather the tables, print the summary."""
    trials = grid_trials(spec)
    out = spec.out.absolute()
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    state: dict[str, dict[str, Any]] = {t.name: _entry(t, Outcome("pending")) for t in trials}
    by_name = {t.name: t for t in trials}

    def report(trial: Trial, outcome: Outcome) -> None:
        state[trial.name] = _entry(trial, outcome)
        write_json(out / "sweep.json", {"file": str(spec.source), "updated_utc": utc_now(), "trials": state})
        line = f"{trial.name}: {outcome.status}" + (f" ({outcome.message})" if outcome.message else "")
        print(f"sweep: {line}", flush=True)

    with locked(out):  # one driver per sweep folder; trials lock their own folders
        outcomes = run_trials(trials, backend, retries, fn=fn, report=report)
        wall = time.perf_counter() - t0
        write_json(out / "sweep.json", {"file": str(spec.source), "updated_utc": utc_now(),
                                        "wall_time_s": round(wall, 1), "trials": state})
        written = gather(trials, outcomes, out)
    _print_summary([(t.name, outcomes[t.name], t.folder) for t in trials], by_name, wall)
    for path in written:
        print(path)
    table = out / "table.md"
    if table in written:
        print(table.read_text())
    return outcomes


def _search(spec: SweepSpec, args: argparse.Namespace, workers: int, retries: int) -> int:
    from toolkit.sweep.search import run_search, summary_rows

    def report(folder: str, state: str, value: float | None, message: str) -> None:
        shown = "" if value is None else f" {spec.search.metric}={value:.4g}"
        print(f"sweep: {folder}: {state}{shown}" + (f" ({message})" if message else ""), flush=True)

    backend = make_backend(args.ray, workers)
    t0 = time.perf_counter()
    try:
        study = run_search(spec, args.search, backend, workers=workers, retries=retries, storage=args.storage,
                           report=report)
    finally:
        backend.close()
    rows = summary_rows(study)
    out = spec.out.absolute()
    study.trials_dataframe().to_csv(out / "search.csv", index=False)
    print(f"{'trial':>5}  {'state':<9} {'value':>10}  folder  params")
    for row in rows:
        value = "" if row["value"] is None else f"{row['value']:.4g}"
        print(f"{row['trial']:>5}  {row['state']:<9} {value:>10}  {row['folder']}  {row['params']}")
    complete = [r for r in rows if r["state"] == "complete"]
    if complete:
        best = study.best_trial
        print(f"best: trial {best.number} ({best.user_attrs.get('folder')}) {spec.search.metric}={best.value:.4g} "
              f"{best.params}")
    print(f"search: {len(rows)} trials in the study, {time.perf_counter() - t0:.1f} s; {out / 'search.csv'}")
    return 0 if complete else 1


def _entry(trial: Trial, outcome: Outcome) -> dict[str, Any]:
    return {"status": outcome.status, "attempts": outcome.attempts, "wall_time_s": round(outcome.wall_s, 1),
            "message": outcome.message, "folder": trial.folder, "argv": trial.argv}


def _print_summary(rows: list[tuple[str, Outcome, str]], by_name: dict[str, Trial], wall: float) -> None:
    width = max([len(r[0]) for r in rows] + [5])
    print(f"{'trial':<{width}}  {'status':<8} {'attempts':>8} {'wall [s]':>9}  folder")
    for name, outcome, folder in rows:
        print(f"{name:<{width}}  {outcome.status:<8} {outcome.attempts:>8} {outcome.wall_s:>9.1f}  {folder}")
        if outcome.message and not outcome.succeeded:
            print(f"{'':<{width}}  {outcome.message}")
    ok = sum(o.succeeded for _, o, _ in rows)
    print(f"sweep: {ok}/{len(rows)} trials succeeded in {wall:.1f} s")


def _with(spec: SweepSpec, **changes: Any) -> SweepSpec:
    from dataclasses import replace

    return replace(spec, **{k: Path(v) if k == "out" else v for k, v in changes.items()})
