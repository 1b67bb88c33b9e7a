"""A PettingZoo ParallelEnv held in a worker process, so one process can hold several simulators.

libsumo runs one simulation per process (``toolkit.highway.simulation``), yet e.g. PettingZoo's
``parallel_seed_test`` builds two envs and steps them interleaved: each goes into its own worker, and
reset/step/render/close (and any other method, via :meth:`SubprocParallelEnv.call`) travel over a pipe.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import traceback
from collections.abc import Callable
from typing import Any

from pettingzoo import ParallelEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper

from toolkit.errors import ToolkitError


def _worker(remote: Any, parent_remote: Any, env_fn: CloudpickleWrapper) -> None:
    parent_remote.close()
    env = None
    try:
        env = env_fn.var()
        while True:
            name, args, kwargs = remote.recv()
            try:
                if name == "_spaces":
                    agents = list(env.possible_agents)
                    result = {
                        "possible_agents": agents,
                        "observation_spaces": {a: env.observation_space(a) for a in agents},
                        "action_spaces": {a: env.action_space(a) for a in agents},
                        "metadata": dict(getattr(env, "metadata", {})),
                        "render_mode": getattr(env, "render_mode", None),
                    }
                elif name == "_close":
                    env.close()
                    remote.send(("ok", None, []))
                    return
                else:
                    result = getattr(env, name)(*args, **kwargs)
                remote.send(("ok", result, list(env.agents)))
            except Exception as exc:  # sent to the caller, who re-raises it; the worker serves on
                remote.send(("error", (type(exc), str(exc), traceback.format_exc()), list(env.agents)))
    except (EOFError, KeyboardInterrupt, BrokenPipeError):
        pass
    finally:
        if env is not None:
            with contextlib.suppress(Exception):  # the worker is going away; nothing to report to
                env.close()


class SubprocParallelEnv(ParallelEnv):
    """Forwards a ParallelEnv built by ``env_fn`` in a worker process; spaces are cached here.

    ``start_method`` as in ``multiprocessing`` (default: forkserver where available, else spawn, as SB3's
    ``SubprocVecEnv``); ``env_fn`` may be a lambda (cloudpickled).
    """

    def __init__(self, env_fn: Callable[[], ParallelEnv], start_method: str | None = None) -> None:
        if start_method is None:
            start_method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        ctx = mp.get_context(start_method)
        self._remote, child = ctx.Pipe()
        self._process = ctx.Process(target=_worker, args=(child, self._remote, CloudpickleWrapper(env_fn)),
                                    daemon=True)
        self._process.start()
        child.close()
        self._closed = False
        self.agents: list[str] = []
        spaces = self._request("_spaces")
        self.possible_agents = spaces["possible_agents"]
        self._observation_spaces = spaces["observation_spaces"]
        self._action_spaces = spaces["action_spaces"]
        self.metadata = spaces["metadata"]
        self.render_mode = spaces["render_mode"]

    def observation_space(self, agent: str):
        return self._observation_spaces[agent]

    def action_space(self, agent: str):
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        return self._request("reset", seed=seed, options=options)

    def step(self, actions: dict[str, Any]):
        return self._request("step", actions)

    def render(self):
        return self._request("render")

    def call(self, name: str, *args: Any, **kwargs: Any) -> Any:
        """Call the worker env's method ``name`` (e.g. ``snapshot``/``restore``); arguments and result pickled."""
        return self._request(name, *args, **kwargs)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._remote.send(("_close", (), {}))
            self._remote.recv()
        except (EOFError, BrokenPipeError, OSError):
            pass
        self._process.join(timeout=10)
        if self._process.is_alive():
            self._process.terminate()
        self._remote.close()

    def __del__(self) -> None:
        if not getattr(self, "_closed", True):
            self.close()

    def _request(self, name: str, *args: Any, **kwargs: Any) -> Any:
        if self._closed:
            raise RuntimeError("the env is closed")
        try:
            self._remote.send((name, args, kwargs))
            status, result, agents = self._remote.recv()
        except (EOFError, BrokenPipeError, ConnectionResetError) as exc:
            raise ToolkitError(f"the env's worker process died (exit code {self._process.exitcode})") from exc
        self.agents = agents
        if status == "error":
            kind, message, trace = result
            raise kind(f"{message}\n--- in the env's worker process:\n{trace}")
        return result
