"""Local job execution keeps the jobs' order and really uses separate processes."""

import os

import pytest

from toolkit.errors import ToolkitError
from toolkit.parallel import run_jobs


def square_and_pid(x):
    return x * x, os.getpid()


def test_local_jobs_run_in_worker_processes_in_order():
    results = run_jobs(square_and_pid, [(k,) for k in range(6)], workers=2)
    assert [r[0] for r in results] == [0, 1, 4, 9, 16, 25]
    assert os.getpid() not in {r[1] for r in results}


def test_single_worker_runs_inline():
    results = run_jobs(square_and_pid, [(3,)], workers=1)
    assert results == [(9, os.getpid())]


def test_ray_missing_is_a_clear_error(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray":
            raise ImportError("no ray")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(ToolkitError, match="needs Ray"):
        run_jobs(square_and_pid, [(1,)], workers=1, use_ray=True)
