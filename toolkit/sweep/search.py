"""``toolkit sweep FILE --search N``: an Optuna study over the ``[search.params]`` ranges, trials as CLI runs.

Each Optuna trial is one command line with its own run folder (``trials/trial-<k>``). Its training is cut into
``stages``: each stage is the same command with a larger ``--timesteps`` and ``--resume`` (the CLI continues the
checkpoint), followed by the command's own evaluation on ``stage-episodes`` episodes, whose mean ``metric`` is
reported to the median pruner; the last stage evaluates with the full ``eval-episodes`` and is the trial's value.

The study lives in a database (a sqlite file ``study.db`` in the sweep folder, or any SQLAlchemy URL), so a
rerun goes on with it and several ``toolkit sweep`` processes, on one machine or several, can share it. Each
process records heartbeats for the trials it runs; a trial whose process died (no heartbeat for ``GRACE_S``)
is failed by the next process to look and re-queued with the same settings and folder (Optuna's
``RetryFailedTrialCallback``), which then continues the folder's training instead of starting over.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from toolkit.errors import ToolkitError
from toolkit.sweep.backends import Backend, TrialFn, outcome_of
from toolkit.sweep.spec import DOTTED_CONFIG, JSON_OPTIONS, Param, Search, SweepSpec, command_options, option_argv
from toolkit.sweep.trials import Outcome, Trial, run_trial, trial_episodes

HEARTBEAT_S = 10  # how often a running trial's heartbeat is written
GRACE_S = 30  # a trial without a heartbeat this long belongs to a dead process and is retried
FOLDER_ATTR = "folder"  # user attribute: the trial's run folder name, kept by its retries


@dataclass
class _Running:
    trial: Any  # optuna.Trial
    options: dict[str, Any]
    folder: str
    stage: int
    attempt: int = 1


def study_url(spec: SweepSpec, override: str | None) -> str:
    """The study's storage: ``--storage``, else the file's ``storage``, else ``<sweep>/study.db``."""
    search = spec.search
    assert search is not None
    url = override or search.storage
    if url:
        return url
    spec.out.absolute().mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{spec.out.absolute() / 'study.db'}"


def open_study(spec: SweepSpec, url: str, retries: int):
    """(storage, study): the study (one per sweep name) created or loaded, with heartbeats and the re-queueing
    of dead trials."""
    try:
        import optuna
    except ImportError:
        raise ToolkitError("--search needs Optuna: pip install -e '.[search]'") from None
    search = spec.search
    assert search is not None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = optuna.storages.RDBStorage(
        url, heartbeat_interval=HEARTBEAT_S, grace_period=GRACE_S,
        heartbeat_stale_trial_callback=_retry_callback(optuna)(max_retry=retries, inherit_intermediate_values=True),
    )
    return storage, optuna.create_study(
        storage=storage, study_name=spec.name, direction=search.direction, load_if_exists=True,
        sampler=optuna.samplers.TPESampler(seed=search.sampler_seed),
        pruner=optuna.pruners.MedianPruner(n_startup_trials=search.startup_trials),
    )


def _retry_callback(optuna: Any) -> Any:
    """Optuna >= 4.9's name for the callback that re-queues a dead process's trial, else the older one."""
    storages = optuna.storages
    return getattr(storages, "RetryHeartbeatStaleTrialCallback", None) or storages.RetryFailedTrialCallback


def stage_targets(search: Search) -> list[int | None]:
    """The ``--timesteps`` of each stage (``[None]``: one stage with the command's default)."""
    total = search.options.get("timesteps")
    if total is None:
        return [None]
    return [math.ceil(total * (i + 1) / search.stages) for i in range(search.stages)]


def trial_options(search: Search, params: dict[str, Any]) -> dict[str, Any]:
    """The search's options with the sampled ``params`` in place (``ppo.x`` and ``config.x`` inside their JSON)."""
    options = {k: (json.loads(json.dumps(v)) if isinstance(v, dict) else v) for k, v in search.options.items()}
    for key, value in params.items():
        head, _, rest = key.partition(".")
        if head in JSON_OPTIONS and rest:
            table = options.setdefault(head, {})
            if not isinstance(table, dict):
                raise ToolkitError(f"[search] {head} must be a table (not a file name) to search {key} inside it")
            if head == "config" and search.command not in DOTTED_CONFIG:
                *parents, leaf = rest.split(".")
                for p in parents:
                    table = table.setdefault(p, {})
                table[leaf] = value
            else:
                table[rest] = value
        else:
            options[key.replace("-", "_")] = value
    return options


def suggest(trial: Any, key: str, param: Param) -> Any:
    if param.choices:
        return trial.suggest_categorical(key, list(param.choices))
    if param.is_int:
        return trial.suggest_int(key, int(param.low), int(param.high), step=int(param.step or 1), log=param.log)
    return trial.suggest_float(key, float(param.low), float(param.high), step=param.step, log=param.log)


def metric_value(trial: Trial, metric: str) -> float:
    """The mean of ``metric`` over the trial's evaluation episodes (a yes/no column as a rate in %)."""
    rows = trial_episodes(trial)
    if rows is None or rows.empty:
        raise ToolkitError(f"trial {trial.name} has no evaluated episodes to read {metric!r} from")
    if metric not in rows.columns:
        raise ToolkitError(f"metric {metric!r} is not a per-episode column; columns: {', '.join(rows.columns)}")
    column = rows[metric]
    return float(column.astype(float).mean() * (100.0 if column.dtype == bool or str(column.dtype) == "boolean"
                                                else 1.0))


def run_search(
    spec: SweepSpec, n_trials: int, backend: Backend, *, workers: int, retries: int, storage: str | None = None,
    fn: TrialFn = run_trial, report: Any = None,
) -> Any:
    """Run trials until the study holds ``n_trials`` (retries of dead ones not counted); returns the study."""
    import optuna

    with warnings.catch_warnings():  # heartbeats with ask-and-tell are "experimental"; they are what we need
        warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
        warnings.filterwarnings("ignore", message="Heartbeat of storage is supposed to be used")
        return _run_search(spec, n_trials, backend, workers=workers, retries=retries, storage=storage, fn=fn,
                           report=report)


def _run_search(
    spec: SweepSpec, n_trials: int, backend: Backend, *, workers: int, retries: int, storage: str | None,
    fn: TrialFn, report: Any,
) -> Any:
    search = spec.search
    assert search is not None
    url = study_url(spec, storage)
    storage_, study = open_study(spec, url, retries)
    targets = stage_targets(search)
    actions = command_options(search.command)
    root = spec.out.absolute()
    running: dict[Future, _Running] = {}

    def trial_of(r: _Running) -> Trial:
        options = dict(r.options)
        if targets[r.stage] is not None:
            options["timesteps"] = targets[r.stage]
        if r.stage < len(targets) - 1:
            options["eval_episodes"] = search.stage_episodes
        return Trial(r.folder, search.command, tuple(option_argv(actions, options)), str(root / "trials" / r.folder),
                     str(root / "logs" / f"{r.folder}.log"), search.cpus)

    def start(r: _Running) -> None:
        running[backend.submit(fn, trial_of(r), r.attempt)] = r

    def finish(r: _Running, state: str, value: float | None = None, message: str = "") -> None:
        import optuna

        if state == "complete":
            study.tell(r.trial, value)
        else:
            study.tell(r.trial, state=optuna.trial.TrialState.PRUNED if state == "pruned"
                       else optuna.trial.TrialState.FAIL)
        if report:
            report(r.folder, state, value, message)

    waited_for_others = False
    while True:
        _fail_stale(study)
        while len(running) < workers and _may_ask(study, n_trials):
            trial = study.ask()
            params = {key: suggest(trial, key, p) for key, p in search.params.items()}
            folder = trial.user_attrs.get(FOLDER_ATTR) or f"trial-{trial.number:04d}"
            trial.set_user_attr(FOLDER_ATTR, folder)
            r = _Running(trial, trial_options(search, params), folder, 0)
            r.stage = _first_stage(root / "trials" / folder, targets)
            start(r)
        if not running:
            if _others_running(study) and not waited_for_others:
                waited_for_others = True  # a dead process's trials turn stale after GRACE_S and are re-queued
                time.sleep(GRACE_S + HEARTBEAT_S)
                continue
            return study
        done, _ = wait(running, timeout=HEARTBEAT_S, return_when=FIRST_COMPLETED)
        for r in running.values():
            storage_.record_heartbeat(r.trial._trial_id)  # as optimize()'s heartbeat thread does
        for future in done:
            r = running.pop(future)
            outcome: Outcome = outcome_of(future, r.attempt)
            if outcome.status == "crashed" and r.attempt <= retries:
                start(replace(r, attempt=r.attempt + 1))
                continue
            if not outcome.succeeded:
                finish(r, "failed", message=outcome.message)
                continue
            try:
                value = metric_value(trial_of(r), search.metric)
            except ToolkitError as exc:
                finish(r, "failed", message=str(exc))
                continue
            if r.stage < len(targets) - 1:
                r.trial.report(value, step=int(targets[r.stage] or r.stage))
                if r.trial.should_prune():
                    finish(r, "pruned", value, f"pruned after {targets[r.stage]} steps")
                    continue
                start(replace(r, stage=r.stage + 1, attempt=1))
                continue
            finish(r, "complete", value)


def _first_stage(folder: Path, targets: list[int | None]) -> int:
    """The stage a (re-queued) trial goes on from: the first not yet trained past in its folder."""
    done = []
    for train in folder.glob("seed*/train.json"):
        try:
            done.append(int(json.loads(train.read_text()).get("requested_timesteps") or 0))
        except (ValueError, json.JSONDecodeError):
            done.append(0)
    trained = min(done) if done else 0
    return next((i for i, t in enumerate(targets) if t is None or t >= trained), len(targets) - 1)


def _may_ask(study: Any, n_trials: int) -> bool:
    """Another trial may start: a re-queued one waits, or fewer than ``n_trials`` were ever started."""
    import optuna

    trials = study.get_trials(deepcopy=False)
    if any(t.state == optuna.trial.TrialState.WAITING for t in trials):
        return True
    originals = [t for t in trials if "failed_trial" not in t.system_attrs]
    return len(originals) < n_trials


def _others_running(study: Any) -> bool:
    import optuna

    return any(t.state == optuna.trial.TrialState.RUNNING for t in study.get_trials(deepcopy=False))


def _fail_stale(study: Any) -> None:
    import optuna

    optuna.storages.fail_stale_trials(study)


def summary_rows(study: Any) -> list[dict[str, Any]]:
    """One row per trial: number, state, value, params, folder."""
    return [{"trial": t.number, "state": t.state.name.lower(), "value": t.value, "params": t.params,
             "folder": t.user_attrs.get(FOLDER_ATTR, "")} for t in study.get_trials(deepcopy=False)]
