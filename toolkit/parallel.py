"""Run independent jobs (training seeds, evaluation chunks) locally in processes or as Ray tasks.

Ray is the distributed engine for sweeps that outgrow one machine: ``--ray`` connects to the cluster in
``RAY_ADDRESS`` (or starts a local one). Jobs write into the run folder, so on a cluster it must be on
storage every node mounts. Each job runs in its own worker process, which keeps libsumo's one simulation
per process. Local worker processes ignore Ctrl-C (``toolkit.workers``): the interrupt reaches this process, which
stops them and re-raises it.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from toolkit.errors import ToolkitError
from toolkit.progress import tracked
from toolkit.workers import sigint_ignored


def run_jobs(
    fn: Callable[..., Any],
    jobs: Sequence[tuple[Any, ...]],
    *,
    workers: int,
    use_ray: bool = False,
    cpus_per_job: float = 1,
    progress: str | None = None,
) -> list[Any]:
    """``[fn(*job) for job in jobs]``, in ``workers`` local processes or as Ray tasks; results in order.

    ``progress`` names the jobs in their progress (``toolkit.progress.tracked``; None: not shown).
    """
    if not jobs:
        return []
    if use_ray:
        return _run_on_ray(fn, jobs, cpus_per_job, progress)
    if workers <= 1:
        return list(tracked((fn(*job) for job in jobs), progress, total=len(jobs)))
    pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs)))
    try:
        with sigint_ignored():  # map starts the workers: they inherit the ignored SIGINT
            results = pool.map(fn, *zip(*jobs, strict=True))
        return list(tracked(results, progress, total=len(jobs)))
    except KeyboardInterrupt:
        _stop(pool)
        raise
    finally:
        pool.shutdown(cancel_futures=True)


def _stop(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's workers at once: the jobs write as they go and resume (an evaluation chunk from its
    complete rows), so waiting for the running ones to finish would only delay the interrupt."""
    processes = list((pool._processes or {}).values())  # private; Python 3.14's terminate_workers() does this
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:
        process.join()


def _run_on_ray(fn: Callable[..., Any], jobs: Sequence[tuple[Any, ...]], cpus: float, progress: str | None):
    try:
        import ray
    except ImportError:
        raise ToolkitError("--ray needs Ray: pip install -e '.[distributed]'") from None
    if not ray.is_initialized():
        ray.init(address=os.environ.get("RAY_ADDRESS"), log_to_driver=False)
    task = ray.remote(num_cpus=cpus)(fn)
    refs = [task.remote(*job) for job in jobs]

    def finished():  # yields as each further task is done
        for done in range(1, len(refs) + 1):
            ray.wait(refs, num_returns=done)
            yield done

    for _ in tracked(finished(), progress, total=len(refs)):
        pass
    return ray.get(refs)
