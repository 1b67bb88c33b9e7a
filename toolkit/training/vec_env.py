"""A VecEnv of several envs per worker process: the light parking envs stepped on both cores.

SB3's ``SubprocVecEnv`` puts one env in each process, so a vector step costs one pipe round trip per env (for
pymunk parking, ~0.1 ms a step, more than the step itself); ``DummyVecEnv`` steps them all in the learner's
process, on one core. ``WorkerGroupVecEnv`` splits the envs into ``n_workers`` contiguous groups, each a
``DummyVecEnv`` in its own process: one round trip per group and step, the groups stepping at once. Env ``i``
gets the seed, the actions and so the episodes it would get as env ``i`` of one ``DummyVecEnv``.

Workers ignore SIGINT: a Ctrl-C reaches the learner alone, which then closes them in order, so no worker dies
mid-message and leaves the learner an ``EOFError`` on top of the ``KeyboardInterrupt``.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import signal
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.common.vec_env.base_vec_env import (
    CloudpickleWrapper,
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

# A worker closes its envs in well under a second; one still running this long after the close request is stuck.
WORKER_EXIT_TIMEOUT_S = 10.0


def _worker(remote: Any, parent_remote: Any, env_fns: CloudpickleWrapper) -> None:
    """Serve one group of envs (a ``DummyVecEnv``) until told to close or the learner goes away."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent_remote.close()
    envs = DummyVecEnv(env_fns.var)
    while True:
        try:
            cmd, data = remote.recv()
        except EOFError:  # the learner is gone
            break
        if cmd == "step":
            envs.step_async(data)
            obs, rewards, dones, infos = envs.step_wait()
            remote.send((obs, rewards, dones, infos, list(envs.reset_infos)))
        elif cmd == "reset":
            envs._seeds, envs._options = list(data[0]), list(data[1])
            obs = envs.reset()
            remote.send((obs, list(envs.reset_infos)))
        elif cmd == "env_method":
            name, args, kwargs, indices = data
            remote.send(envs.env_method(name, *args, indices=indices, **kwargs))
        elif cmd == "get_attr":
            remote.send(envs.get_attr(data[0], indices=data[1]))
        elif cmd == "set_attr":
            remote.send(envs.set_attr(data[0], data[1], indices=data[2]))
        elif cmd == "has_attr":
            remote.send(envs.has_attr(data))
        elif cmd == "is_wrapped":
            remote.send(envs.env_is_wrapped(data[0], indices=data[1]))
        elif cmd == "get_images":
            remote.send(list(envs.get_images()))
        elif cmd == "spaces":
            remote.send((envs.observation_space, envs.action_space))
        elif cmd == "close":
            envs.close()
            remote.close()
            break
        else:
            raise ValueError(f"unknown command {cmd!r}")


def close_workers(remotes: Sequence[Any], processes: Sequence[Any]) -> None:
    """Ask each env worker to close and reap it, also when Ctrl-C cut a step short (this class's workers and
    SB3's ``SubprocVecEnv``'s take the same ``("close", None)``).

    Nothing is read: after an interrupt between two workers' replies one reply is taken already and another waits in
    its pipe, so reading (as SB3's own close does) would hang; a worker reads the close request after its reply
    either way. One not gone after ``WORKER_EXIT_TIMEOUT_S`` is terminated.
    """
    for remote in remotes:
        with contextlib.suppress(OSError):  # a worker already gone cannot be asked
            remote.send(("close", None))
    for process in processes:
        process.join(WORKER_EXIT_TIMEOUT_S)
        if process.is_alive():
            process.terminate()
            process.join()
    for remote in remotes:
        remote.close()


def _concat(parts: Sequence[VecEnvObs], space: spaces.Space) -> VecEnvObs:
    """The groups' stacked observations as one stack, in env order."""
    if isinstance(space, spaces.Dict):
        return {key: np.concatenate([p[key] for p in parts]) for key in space.spaces}  # type: ignore[index]
    return np.concatenate(parts)  # type: ignore[arg-type]


class WorkerGroupVecEnv(VecEnv):
    """``len(env_fns)`` envs in ``n_workers`` processes (module docstring); SB3's VecEnv API."""

    def __init__(self, env_fns: list[Callable[[], gym.Env]], n_workers: int, start_method: str | None = None) -> None:
        if not 1 <= n_workers <= len(env_fns):
            raise ValueError(f"n_workers must be between 1 and the number of envs ({len(env_fns)}), got {n_workers}")
        ctx = mp.get_context(start_method or ("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"))
        bounds = np.linspace(0, len(env_fns), n_workers + 1).round().astype(int)
        self._groups = [range(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        self.remotes, self.processes = [], []
        for group in self._groups:
            remote, work_remote = ctx.Pipe()
            fns = CloudpickleWrapper([env_fns[i] for i in group])
            process = ctx.Process(target=_worker, args=(work_remote, remote, fns), daemon=True)
            process.start()
            work_remote.close()
            self.remotes.append(remote)
            self.processes.append(process)
        self.waiting = self.closed = False
        self.remotes[0].send(("spaces", None))
        observation_space, action_space = self.remotes[0].recv()
        super().__init__(len(env_fns), observation_space, action_space)  # asks the workers for render_mode

    # --------------------------------------------------------------------------------------------- stepping
    def step_async(self, actions: np.ndarray) -> None:
        for remote, group in zip(self.remotes, self._groups, strict=True):
            remote.send(("step", actions[group.start:group.stop]))
        self.waiting = True

    def step_wait(self) -> VecEnvStepReturn:
        results = [remote.recv() for remote in self.remotes]
        self.waiting = False
        obs, rewards, dones, infos, reset_infos = zip(*results, strict=True)
        self.reset_infos = [info for part in reset_infos for info in part]
        return (_concat(obs, self.observation_space), np.concatenate(rewards), np.concatenate(dones),
                [info for part in infos for info in part])

    def reset(self) -> VecEnvObs:
        for remote, group in zip(self.remotes, self._groups, strict=True):
            remote.send(("reset", ([self._seeds[i] for i in group], [self._options[i] for i in group])))
        results = [remote.recv() for remote in self.remotes]
        obs, reset_infos = zip(*results, strict=True)
        self.reset_infos = [info for part in reset_infos for info in part]
        self._reset_seeds()
        self._reset_options()
        return _concat(obs, self.observation_space)

    def close(self) -> None:
        if not self.closed:
            close_workers(self.remotes, self.processes)
            self.waiting, self.closed = False, True

    # ---------------------------------------------------------------------------------- per-env calls
    def _calls(self, cmd: str, indices: VecEnvIndices, *data: Any) -> list[Any]:
        """Send ``cmd`` to the workers holding ``indices``, each with its own local indices; answers in env order."""
        wanted = self._get_indices(indices)
        asked = []
        for remote, group in zip(self.remotes, self._groups, strict=True):
            local = [i - group.start for i in wanted if i in group]
            if local:
                remote.send((cmd, (*data, local)))
                asked.append((remote, local, group))
        answers: dict[int, Any] = {}
        for remote, local, group in asked:
            for i, value in zip(local, remote.recv() or [None] * len(local), strict=True):
                answers[group.start + i] = value
        return [answers[i] for i in wanted]

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        return self._calls("env_method", indices, method_name, method_args, method_kwargs)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._calls("get_attr", indices, attr_name)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._calls("set_attr", indices, attr_name, value)

    def has_attr(self, attr_name: str) -> bool:
        for remote in self.remotes:
            remote.send(("has_attr", attr_name))
        return all([remote.recv() for remote in self.remotes])

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return self._calls("is_wrapped", indices, wrapper_class)

    def get_images(self) -> Sequence[np.ndarray | None]:
        for remote in self.remotes:
            remote.send(("get_images", None))
        return [image for remote in self.remotes for image in remote.recv()]
