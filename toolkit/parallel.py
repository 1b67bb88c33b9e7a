"""Run independent jobs (training seeds, evaluation chunks) locally in processes or as Ray tasks.

Ray is the distributed engine for sweeps that outgrow one machine: ``--ray`` connects to the cluster in
``RAY_ADDRESS`` (or starts a local one). Jobs write into the run folder, so on a cluster it must be on
storage every node mounts. Each job runs in its own worker process, which keeps libsumo's one simulation
per process.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from toolkit.errors import ToolkitError


def run_jobs(
    fn: Callable[..., Any],
    jobs: Sequence[tuple[Any, ...]],
    *,
    workers: int,
    use_ray: bool = False,
    cpus_per_job: float = 1,
    progress: str | None = None,
) -> list[Any]:
    """``[fn(*job) for job in jobs]``, in ``workers`` local processes or as Ray tasks; results in order."""
    if not jobs:
        return []
    if use_ray:
        return _run_on_ray(fn, jobs, cpus_per_job, progress)
    if workers <= 1:
        return [fn(*job) for job in _bar(jobs, progress)]
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs))) as pool:
        return list(_bar(pool.map(fn, *zip(*jobs, strict=True)), progress, total=len(jobs)))


def _run_on_ray(fn: Callable[..., Any], jobs: Sequence[tuple[Any, ...]], cpus: float, progress: str | None):
    try:
        import ray
    except ImportError:
        raise ToolkitError("--ray needs Ray: pip install -e '.[distributed]'") from None
    if not ray.is_initialized():
        ray.init(address=os.environ.get("RAY_ADDRESS"), log_to_driver=False)
    task = ray.remote(num_cpus=cpus)(fn)
    refs = [task.remote(*job) for job in jobs]
    for _ in _bar(range(len(refs)), progress):
        ray.wait(refs, num_returns=min(len(refs), _ + 1))
    return ray.get(refs)


def _bar(iterable, desc: str | None, total: int | None = None):
    if desc is None:
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit="job")
