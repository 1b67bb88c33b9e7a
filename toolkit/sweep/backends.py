"""Where trials run: a fresh local process per attempt (a pool of ``workers``), or a Ray task per attempt.

Both hand back ``concurrent.futures.Future``s, so one loop (``run_trials``) waits on either and retries crashed
attempts; the queueing is the thread pool's or Ray's, not ours. Every attempt gets a process of its own and
never reuses one (libsumo holds one simulation per process, and a trial that dies takes nothing else with it):
locally a spawned ``multiprocessing.Process``, on Ray a task with ``max_calls=1`` and the trial's CPU request.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from typing import Any, Protocol

from toolkit.errors import ToolkitError
from toolkit.sweep.trials import Outcome, Trial, finished, run_trial

TrialFn = Callable[[Trial, int], Outcome]


class Backend(Protocol):
    """Starts one attempt of a trial and returns its future ``Outcome``."""

    def submit(self, fn: TrialFn, trial: Trial, attempt: int) -> Future: ...

    def close(self) -> None: ...


class LocalBackend:
    """``workers`` attempts at a time, each in a new spawned process (no state shared between trials)."""

    def __init__(self, workers: int) -> None:
        self.pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="trial")

    def submit(self, fn: TrialFn, trial: Trial, attempt: int) -> Future:
        return self.pool.submit(_in_new_process, fn, trial, attempt)

    def close(self) -> None:
        self.pool.shutdown(wait=True)


class RayBackend:
    """Each attempt a Ray task requesting the trial's CPUs, in a worker process used for that task only."""

    def __init__(self, address: str | None = None, num_cpus: int | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise ToolkitError("--ray needs Ray: pip install -e '.[distributed]'") from None
        self.ray = ray
        if not ray.is_initialized():
            address = address or os.environ.get("RAY_ADDRESS")
            ray.init(address=address, num_cpus=None if address else num_cpus, log_to_driver=False)
        self.capacity = float(ray.cluster_resources().get("CPU", 0))
        self._tasks: dict[Any, Any] = {}

    def submit(self, fn: TrialFn, trial: Trial, attempt: int) -> Future:
        if trial.cpus > self.capacity:
            raise ToolkitError(f"trial {trial.name} asks for {trial.cpus:g} CPUs; the Ray cluster has "
                               f"{self.capacity:g} (lower cpus in the sweep file)")
        if fn not in self._tasks:
            self._tasks[fn] = self.ray.remote(max_calls=1, max_retries=0)(fn)
        return self._tasks[fn].options(num_cpus=trial.cpus).remote(trial, attempt).future()

    def close(self) -> None:
        """Ray stays up: a later sweep in this process, or the user's cluster, reuses it."""


def make_backend(ray: bool, workers: int) -> Backend:
    """Ray when ``--ray`` or ``RAY_ADDRESS`` says so, else the local pool."""
    if ray or os.environ.get("RAY_ADDRESS"):
        return RayBackend()
    return LocalBackend(workers)


def outcome_of(future: Future, attempt: int) -> Outcome:
    """The attempt's ``Outcome``; a process or Ray worker that died is a crash."""
    try:
        outcome = future.result()
    except ToolkitError:
        raise
    except Exception as exc:  # noqa: BLE001 - e.g. ray's WorkerCrashedError: the trial, not the sweep, failed
        first = str(exc).strip().splitlines()
        return Outcome("crashed", 0.0, f"{type(exc).__name__}: {first[-1] if first else ''}", attempt)
    return outcome


def run_trials(
    trials: list[Trial], backend: Backend, retries: int, *, fn: TrialFn = run_trial,
    report: Callable[[Trial, Outcome], None] | None = None,
) -> dict[str, Outcome]:
    """Run every unfinished trial, retrying a crashed one up to ``retries`` times (continuing its folder); the
    others go on whatever one does. Returns each trial's outcome by name."""
    outcomes: dict[str, Outcome] = {}
    pending: dict[Future, tuple[Trial, int]] = {}
    for trial in trials:
        done = finished(trial)
        if done is not None:
            outcomes[trial.name] = Outcome("skipped", done.get("wall_time_s", 0.0), "finished earlier", 0)
            if report:
                report(trial, outcomes[trial.name])
        else:
            pending[backend.submit(fn, trial, 1)] = (trial, 1)
    while pending:
        done_now, _ = wait(pending, return_when=FIRST_COMPLETED)
        for future in done_now:
            trial, attempt = pending.pop(future)
            outcome = outcome_of(future, attempt)
            if outcome.status == "crashed" and attempt <= retries:
                if report:
                    report(trial, Outcome("retrying", outcome.wall_s, outcome.message, attempt))
                pending[backend.submit(fn, trial, attempt + 1)] = (trial, attempt + 1)
                continue
            outcomes[trial.name] = outcome
            if report:
                report(trial, outcome)
    return outcomes


def _in_new_process(fn: TrialFn, trial: Trial, attempt: int) -> Outcome:
    """Run ``fn(trial, attempt)`` in a new spawned process and bring its ``Outcome`` back (or its death)."""
    context = multiprocessing.get_context("spawn")
    receive, send = context.Pipe(duplex=False)
    process = context.Process(target=_child, args=(send, fn, trial, attempt), name=f"trial-{trial.name}")
    process.start()
    send.close()
    try:
        outcome = receive.recv()
    except EOFError:
        outcome = None
    process.join()
    receive.close()
    if outcome is None:
        return Outcome("crashed", 0.0, f"the trial's process died (exit code {process.exitcode})", attempt)
    return outcome


def _child(send: Any, fn: TrialFn, trial: Trial, attempt: int) -> None:
    # As Ray does for a task: math libraries (of this process and its env processes) use the trial's CPUs, not
    # every core each, so parallel trials do not oversubscribe the machine.
    os.environ.setdefault("OMP_NUM_THREADS", str(max(int(trial.cpus), 1)))
    try:
        outcome = fn(trial, attempt)
    except KeyboardInterrupt:  # Ctrl-C reaches the trials too: stopped, not crashed, so not retried
        outcome = Outcome("interrupted", 0.0, "interrupted; rerun the sweep to resume it", attempt)
    except Exception as exc:  # noqa: BLE001 - fn is meant not to raise; if it does, it is the trial's crash
        outcome = Outcome("crashed", 0.0, f"{type(exc).__name__}: {exc}", attempt)
    send.send(outcome)
    send.close()
