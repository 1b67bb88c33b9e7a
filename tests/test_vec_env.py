"""The worker-group VecEnv: the episodes of one DummyVecEnv, on several processes; the throughput bench's ratio."""

from __future__ import annotations

import importlib.util
import os
import signal
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from toolkit.errors import ToolkitError
from toolkit.training.trainer import import_env_package, make_vec_env
from toolkit.training.vec_env import WorkerGroupVecEnv

ENV_ID = "parking/Perpendicular-v0"
ROOT = Path(__file__).resolve().parents[1]


def _build() -> gym.Env:
    import_env_package(ENV_ID)
    return gym.make(ENV_ID)


def _rollout(venv, steps: int, seed: int = 3):
    venv.seed(seed)
    obs = [venv.reset()]
    rng = np.random.default_rng(0)
    rewards, dones, successes = [], [], []
    for _ in range(steps):
        action = rng.uniform(-1, 1, size=(venv.num_envs, *venv.action_space.shape)).astype(np.float32)
        o, r, d, infos = venv.step(action)
        obs.append(o)
        rewards.append(r)
        dones.append(d)
        successes.append([info.get("is_success") for info in infos])
    return np.stack(obs), np.stack(rewards), np.stack(dones), successes


def test_worker_groups_give_the_seeded_episodes_of_one_dummy_vec_env_bit_for_bit():
    single = DummyVecEnv([_build] * 5)
    grouped = WorkerGroupVecEnv([_build] * 5, n_workers=2)
    try:
        a, b = _rollout(single, 300), _rollout(grouped, 300)
    finally:
        single.close()
        grouped.close()
    assert a[2].any(), "the rollout must cross episode ends (auto-reset) to test them"
    for x, y in zip(a[:3], b[:3], strict=True):
        np.testing.assert_array_equal(x, y)
    assert a[3] == b[3]


def test_per_env_calls_reach_the_env_they_name():
    venv = WorkerGroupVecEnv([_build] * 4, n_workers=3)  # groups of 1, 2 and 1 envs
    try:
        before = venv.env_method("get_phase")
        venv.env_method("set_phase", 2, indices=[1, 3])
        assert venv.env_method("get_phase") == [before[0], 2, before[2], 2]
        venv.set_attr("marker", 7, indices=[2])
        assert venv.get_attr("marker", indices=[2]) == [7]
        assert venv.has_attr("config") and not venv.has_attr("marker")
    finally:
        venv.close()
    assert all(p.exitcode == 0 for p in venv.processes)


def test_a_ctrl_c_reaching_a_worker_leaves_it_serving():
    venv = WorkerGroupVecEnv([_build] * 2, n_workers=2)
    try:
        venv.reset()
        os.kill(venv.processes[0].pid, signal.SIGINT)
        venv.step(np.zeros((2, *venv.action_space.shape), dtype=np.float32))
        assert all(p.is_alive() for p in venv.processes)
    finally:
        venv.close()
    assert all(p.exitcode == 0 for p in venv.processes)


def test_close_after_a_step_cut_short_between_two_groups_replies_does_not_hang():
    venv = WorkerGroupVecEnv([_build] * 2, n_workers=2)
    venv.reset()
    venv.step_async(np.zeros((2, *venv.action_space.shape), dtype=np.float32))
    venv.remotes[0].recv()  # Ctrl-C lands here: the first group's reply taken, the second's still in its pipe
    venv.close()
    assert all(p.exitcode == 0 for p in venv.processes)


def test_more_workers_than_envs_is_refused():
    with pytest.raises(ToolkitError, match="env workers"):
        make_vec_env(ENV_ID, {}, n_envs=2, seed=0, env_workers=3)


def _bench():
    spec = importlib.util.spec_from_file_location("bench_training_throughput",
                                                  ROOT / "benchmarks" / "bench_training_throughput.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_the_throughput_ratio_refuses_two_env_configs():
    bench = _bench()
    raw = bench.Measurement("raw env", ENV_ID, {"overrides": {"lidar.range_m": 10.0}}, 10_000.0, {})
    same = bench.Measurement("2 workers", ENV_ID, {"overrides": {"lidar.range_m": 10.0}}, 7_500.0, {})
    other = bench.Measurement("2 workers", ENV_ID, {"overrides": {"phases.3.npv_range": [10, 20]}}, 7_500.0, {})
    assert bench.throughput_ratio(same, raw) == pytest.approx(0.75)
    with pytest.raises(ValueError, match="one env config"):
        bench.throughput_ratio(other, raw)
